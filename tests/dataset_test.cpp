// Readers: the Bonn layout in its naming variants, folders and zips, manifests, and every kind of
// bad input, each of which must give an error that names the file or entry.
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <fstream>
#include <span>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cstring>

#include <OpenImageIO/imageio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "data/bonn_layout.h"
#include "data/dataset.h"
#include "image/image.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using test::TempDir;
using ::testing::HasSubstr;

const std::vector<Angles> kLights = {{0, 0}, {30, 0}, {30, 120}, {60, 240}};
const std::vector<Angles> kViews = {{0, 0}, {45, 90}};

// Expects `body` to throw btf::Error whose message contains every fragment.
template <class F>
void expect_error(F&& body, std::initializer_list<std::string> fragments) {
    try {
        body();
        ADD_FAILURE() << "expected an error containing '" << *fragments.begin() << "'";
    } catch (const Error& e) {
        for (const std::string& f : fragments) EXPECT_THAT(e.what(), HasSubstr(f));
    }
}

TEST(BonnNames, ParsesTokensByPatternNotPosition) {
    const auto a = parse_bonn_path("tv015_pv060/00042 tl030 pl090 tv015 pv060.jpg");
    ASSERT_TRUE(a);
    EXPECT_EQ(a->light.theta_deg, 30);
    EXPECT_EQ(a->light.phi_deg, 90);
    EXPECT_EQ(a->view.theta_deg, 15);
    EXPECT_EQ(a->view.phi_deg, 60);
    // Flat, underscores, other order, mixed case.
    const auto b = parse_bonn_path("PV060_tv015_Tl030_pl090.png");
    ASSERT_TRUE(b);
    EXPECT_EQ(b->light.theta_deg, 30);
    EXPECT_EQ(b->view.phi_deg, 60);
    // View tokens only in the folder.
    const auto c = parse_bonn_path("tv075_pv345/tl060_pl018.jpg");
    ASSERT_TRUE(c);
    EXPECT_EQ(c->view.theta_deg, 75);
    EXPECT_EQ(c->view.phi_deg, 345);
    EXPECT_EQ(c->light.phi_deg, 18);
    // Fractional degrees.
    const auto d = parse_bonn_path("tl7.5 pl0 tv0 pv0.exr");
    ASSERT_TRUE(d);
    EXPECT_DOUBLE_EQ(d->light.theta_deg, 7.5);
    // Not a BTF image at all.
    EXPECT_FALSE(parse_bonn_path("preview.png"));
    EXPECT_FALSE(parse_bonn_path("mask.png"));
}

TEST(BonnNames, PartialOrConflictingTokensAreErrors) {
    expect_error([] { parse_bonn_path("tl000 pl000.png"); }, {"tl000 pl000.png", "tv, pv"});
    expect_error([] { parse_bonn_path("tv015_pv000/tl000 pl000 tv030 pv000 tv045.png"); }, {"'tv'", "two values"});
}

TEST(BonnNames, WriterNamesParseBack) {
    for (std::size_t i = 0; i < kLights.size(); ++i) {
        const BonnAngles angles{kLights[i], kViews[i % 2]};
        const fs::path p = bonn_image_path(i, angles, "png");
        const auto back = parse_bonn_path(p);
        ASSERT_TRUE(back) << p;
        EXPECT_EQ(back->light.theta_deg, angles.light.theta_deg);
        EXPECT_EQ(back->light.phi_deg, angles.light.phi_deg);
        EXPECT_EQ(back->view.theta_deg, angles.view.theta_deg);
        EXPECT_EQ(back->view.phi_deg, angles.view.phi_deg);
    }
    EXPECT_EQ(bonn_image_path(7, {{15, 60}, {30, 330}}, ".png").generic_string(),
              "tv030_pv330/00007 tl015 pl060 tv030 pv330.png");
    const auto frac = parse_bonn_path(bonn_image_path(0, {{12.345678, 1.5}, {0, 0}}, ".png"));
    ASSERT_TRUE(frac);
    EXPECT_NEAR(frac->light.theta_deg, 12.345678, 1e-9);
}

TEST(Directions, Bonn81Sampling) {
    const DirectionSet bonn = DirectionSet::bonn81();
    ASSERT_EQ(bonn.size(), 81u);
    EXPECT_NEAR(bonn[0].z, 1.0, 1e-12);
    // Ring sizes 1, 6, 12, 18, 20, 24 at theta 0..75.
    const int rings[] = {1, 6, 12, 18, 20, 24};
    std::size_t i = 0;
    for (int r = 0; r < 6; ++r)
        for (int k = 0; k < rings[r]; ++k, ++i) {
            const Angles a = angles_from_direction(bonn[i]);
            EXPECT_NEAR(a.theta_deg, 15.0 * r, 1e-9) << i;
            if (r > 0) {
                EXPECT_NEAR(a.phi_deg, 360.0 * k / rings[r], 1e-9) << i;
            }
            EXPECT_NEAR(glm::length(bonn[i]), 1.0, 1e-12);
        }
    EXPECT_EQ(i, 81u);
    // (theta, phi) -> (sin t cos p, sin t sin p, cos t)
    const Vec3 d = direction_from_angles({60, 90});
    EXPECT_NEAR(d.x, 0, 1e-12);
    EXPECT_NEAR(d.y, std::sin(M_PI / 3), 1e-12);
    EXPECT_NEAR(d.z, 0.5, 1e-12);
}

TEST(Directions, RejectsBadVectors) {
    expect_error([] { DirectionSet::from_vectors({{0, 0, 1}, {0, 0, 2}}, "light"); }, {"light 1", "not unit length"});
    expect_error([] { DirectionSet::from_vectors({{0, 0.6, -0.8}}, "view"); }, {"view 0", "below the horizon"});
    expect_error([] { DirectionSet::from_vectors({{0, 0, 1}, {0, 0, 1}}, "light"); }, {"light 1 repeats light 0"});
    expect_error([] { DirectionSet::from_vectors({{NAN, 0, 1}}, "light"); }, {"not finite"});
}

TEST(Directions, ReadsDirectionFiles) {
    TempDir dir;
    test::write_file(dir / "angles.txt", "# theta phi\n0 0\n\n45 90  # a comment\n");
    const DirectionSet a = read_direction_file((dir / "angles.txt").string(), "light");
    ASSERT_EQ(a.size(), 2u);
    EXPECT_LT(glm::length(a[1] - direction_from_angles({45, 90})), 1e-12);
    test::write_file(dir / "vectors.txt", "0 0 1\n0.6 0 0.8\n");
    EXPECT_EQ(read_direction_file((dir / "vectors.txt").string(), "view").size(), 2u);
    test::write_file(dir / "bad.txt", "0 0 1\n0 0.6 -0.8\n");
    EXPECT_THAT(test::error_of([&] { read_direction_file((dir / "bad.txt").string(), "view"); }),
                HasSubstr("bad.txt:2: direction (0, 0.6, -0.8) points below the horizon"));
    test::write_file(dir / "mixed.txt", "0 0\n0 0 1\n");
    EXPECT_THAT(test::error_of([&] { read_direction_file((dir / "mixed.txt").string(), "view"); }), HasSubstr("mixed.txt:2"));
    test::write_file(dir / "empty.txt", "# nothing\n");
    EXPECT_THAT(test::error_of([&] { read_direction_file((dir / "empty.txt").string(), "view"); }), HasSubstr("holds no view"));
}

TEST(BonnReader, ReadsFolderInBonnOrder) {
    TempDir dir;
    test::write_bonn_dataset(dir.path(), kLights, kViews, 5, 3, PixelFormat::uint16, test::test_pattern);
    const Dataset d = Dataset::open(dir.path());
    EXPECT_EQ(d.format(), DatasetFormat::bonn);
    EXPECT_EQ(d.width(), 5u);
    EXPECT_EQ(d.height(), 3u);
    ASSERT_EQ(d.sample_count(), 8u);
    EXPECT_TRUE(d.is_grid());
    ASSERT_EQ(d.lights().size(), 4u);
    ASSERT_EQ(d.views().size(), 2u);
    for (std::size_t v = 0; v < 2; ++v)
        for (std::size_t l = 0; l < 4; ++l) {
            const std::size_t s = v * 4 + l;
            EXPECT_LT(glm::length(d.light_of(s) - direction_from_angles(kLights[l])), 1e-9);
            EXPECT_LT(glm::length(d.view_of(s) - direction_from_angles(kViews[v])), 1e-9);
            const Image image = d.read_image(s);
            EXPECT_NEAR(image.at(2, 1, 1), test::test_pattern(2, 1, 1, s), 1.0 / 65535);
        }
}

TEST(BonnReader, OtherNamingVariantsAndZip) {
    TempDir dir;
    const fs::path flat = dir / "flat";
    fs::create_directories(flat);
    // Flat "tl_pl_tv_pv" names, JPEG-free but 8-bit, in reverse Bonn order on disk.
    for (std::size_t v = 0; v < kViews.size(); ++v)
        for (std::size_t l = 0; l < kLights.size(); ++l) {
            Image image(4, 4, 3, static_cast<float>(v * 4 + l) / 10.0f);
            write_image(flat / cat("tl", kLights[l].theta_deg, "_pl", kLights[l].phi_deg, "_tv", kViews[v].theta_deg, "_pv",
                                   kViews[v].phi_deg, ".png"),
                        image, PixelFormat::uint8);
        }
    test::write_file(flat / "README.txt", "not an image");
    Image preview(2, 2, 3);
    write_image(flat / "preview.png", preview, PixelFormat::uint8);
    for (const fs::path& source : {flat, dir / "flat.zip"}) {
        if (source.extension() == ".zip") test::zip_folder(flat, source);
        const Dataset d = Dataset::open(source);
        ASSERT_EQ(d.sample_count(), 8u) << source;
        EXPECT_EQ(d.width(), 4u);
        for (std::size_t s = 0; s < 8; ++s)
            EXPECT_NEAR(d.read_image(s).at(1, 1, 0), std::round(s / 10.0 * 255) / 255, 1e-6) << source << " " << s;
    }
}

TEST(BonnReader, JpegWithViewTokensInFolders) {
    TempDir dir;
    for (std::size_t v = 0; v < kViews.size(); ++v)
        for (std::size_t l = 0; l < kLights.size(); ++l) {
            const fs::path folder = dir / cat("tv", kViews[v].theta_deg, "_pv", kViews[v].phi_deg);
            fs::create_directories(folder);
            write_image(folder / cat("tl", kLights[l].theta_deg, "_pl", kLights[l].phi_deg, ".jpg"),
                        Image(8, 8, 3, 0.2f + 0.1f * float(v * 4 + l)), PixelFormat::uint8);
        }
    const Dataset d = Dataset::open(dir.path());
    ASSERT_EQ(d.sample_count(), 8u);
    EXPECT_EQ(d.views().size(), 2u);
    for (std::size_t s = 0; s < 8; ++s) EXPECT_NEAR(d.read_image(s).at(4, 4, 1), 0.2 + 0.1 * s, 2.0 / 255) << s;
}

TEST(BonnReader, SrgbDecodeOption) {
    TempDir dir;
    test::write_bonn_dataset(dir.path(), {{0, 0}}, {{0, 0}}, 2, 2, PixelFormat::uint8,
                             [](uint32_t, uint32_t, uint32_t, std::size_t) { return 128.0f / 255.0f; });
    EXPECT_NEAR(Dataset::open(dir.path()).read_image(0).at(0, 0, 0), 128.0 / 255, 1e-7);
    DatasetOptions srgb;
    srgb.decode = Decode::srgb;
    EXPECT_NEAR(Dataset::open(dir.path(), srgb).read_image(0).at(0, 0, 0), 0.2158605, 1e-6);
}

TEST(BonnReader, MissingPairIsAnError) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(dir.path(), kLights, kViews, 3, 3, PixelFormat::uint8, test::test_pattern);
    fs::remove(files[5]);  // view 1, light 1: (theta 30, phi 0) under view (45, 90)
    expect_error([&] { Dataset::open(dir.path()); }, {"1 of 8 direction pairs", "light (theta 30, phi 0) view (theta 45, phi 90)"});
}

TEST(BonnReader, DuplicatePairIsAnError) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(dir.path(), kLights, kViews, 3, 3, PixelFormat::uint8, test::test_pattern);
    fs::copy_file(files[2], dir / "tl030_pl120_tv000_pv000.png");
    expect_error([&] { Dataset::open(dir.path()); }, {"duplicate direction pair", "tl030_pl120_tv000_pv000.png", files[2].filename().string()});
}

TEST(BonnReader, EmptyOrTokenlessFolderIsAnError) {
    TempDir dir;
    expect_error([&] { Dataset::open(dir.path()); }, {dir.path().string(), "no Bonn-layout images"});
    Image image(2, 2, 3);
    write_image(dir / "a.png", image, PixelFormat::uint8);
    expect_error([&] { Dataset::open(dir.path()); }, {"no Bonn-layout images"});
    expect_error([&] { Dataset::open(dir / "absent"); }, {"absent", "no such file"});
    test::write_file(dir / "x.txt", "");
    expect_error([&] { Dataset::open(dir / "x.txt"); }, {"x.txt", "not a dataset"});
}

TEST(BonnReader, ImagesOfDifferentSizesAreAnError) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(dir.path(), kLights, kViews, 4, 4, PixelFormat::uint8, test::test_pattern);
    write_image(files[3], Image(5, 4, 3), PixelFormat::uint8);
    const Dataset d = Dataset::open(dir.path());
    expect_error([&] { d.read_image(3); }, {files[3].string(), "5x4", "4x4"});
}

TEST(BonnReader, TruncatedAndCorruptFilesAreErrors) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(dir.path(), kLights, kViews, 16, 16, PixelFormat::uint8, test::test_pattern);
    fs::resize_file(files[1], fs::file_size(files[1]) / 2);
    test::write_file(files[2], "this is not a PNG file");
    const Dataset d = Dataset::open(dir.path());
    expect_error([&] { d.read_image(1); }, {files[1].string()});
    expect_error([&] { d.read_image(2); }, {files[2].string()});
    EXPECT_NO_THROW(d.read_image(0));
}

TEST(BonnReader, NonFiniteValuesAreErrorsWithTheirLocation) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(
        dir.path(), {{0, 0}}, {{0, 0}, {15, 0}}, 4, 3, PixelFormat::float32,
        [](uint32_t x, uint32_t y, uint32_t c, std::size_t s) {
            return s == 1 && x == 2 && y == 1 && c == 2 ? std::numeric_limits<float>::infinity() : 0.5f;
        });
    const Dataset d = Dataset::open(dir.path());
    EXPECT_NO_THROW(d.read_image(0));
    expect_error([&] { d.read_image(1); }, {files[1].string(), "pixel (2, 1) channel 2", "infinite"});
}

// --- manifests ---------------------------------------------------------------------------------

void write_manifest_images(const fs::path& dir, int count) {
    for (int i = 0; i < count; ++i) write_image(dir / cat("img", i, ".png"), Image(3, 2, 3, 0.5f), PixelFormat::uint16);
}

TEST(ManifestReader, ReadsSamplesWithIntensity) {
    TempDir dir;
    write_manifest_images(dir.path(), 3);
    test::write_file(dir / "manifest.json", R"({"format": "btf-manifest", "version": 1, "samples": [
        {"image": "img0.png", "light": [0, 0, 1], "view": [0, 0, 1]},
        {"image": "img1.png", "light": [0.6, 0, 0.8], "view": [0, 0, 1], "intensity": [2, 4, 0.5]},
        {"image": "img2.png", "light": [0.6, 0, 0.8], "view": [0, 0.6, 0.8], "intensity": 2}]})");
    for (const fs::path& p : {dir.path(), dir / "manifest.json"}) {
        const Dataset d = Dataset::open(p);
        EXPECT_EQ(d.format(), DatasetFormat::manifest);
        ASSERT_EQ(d.sample_count(), 3u);
        EXPECT_EQ(d.lights().size(), 2u);
        EXPECT_EQ(d.views().size(), 2u);
        EXPECT_FALSE(d.is_grid());
        EXPECT_EQ(d.width(), 3u);
        const Image i1 = d.read_image(1);
        EXPECT_NEAR(i1.at(0, 0, 0), 0.25, 1e-4);
        EXPECT_NEAR(i1.at(0, 0, 1), 0.125, 1e-4);
        EXPECT_NEAR(i1.at(0, 0, 2), 1.0, 1e-4);
        EXPECT_NEAR(d.read_image(2).at(1, 1, 2), 0.25, 1e-4);
    }
    // The same inside a zip.
    test::zip_folder(dir.path(), dir / "m.zip");
    EXPECT_EQ(Dataset::open(dir / "m.zip").sample_count(), 3u);
}

TEST(ManifestReader, BadManifestsNameTheEntry) {
    TempDir dir;
    write_manifest_images(dir.path(), 2);
    auto with_samples = [&](const std::string& samples) {
        test::write_file(dir / "manifest.json",
                         R"({"format": "btf-manifest", "version": 1, "samples": [)" + samples + "]}");
        return dir / "manifest.json";
    };
    const std::string ok0 = R"({"image": "img0.png", "light": [0, 0, 1], "view": [0, 0, 1]})";
    expect_error([&] { Dataset::open(with_samples(ok0 + R"(, {"image": "img1.png", "light": [0, 0, 1.2], "view": [0, 0, 1]})")); },
                 {"samples[1].light", "not unit length"});
    expect_error([&] { Dataset::open(with_samples(ok0 + R"(, {"image": "img1.png", "light": [0, 0, 1], "view": [0.6, 0, -0.8]})")); },
                 {"samples[1].view", "below the horizon"});
    expect_error([&] { Dataset::open(with_samples(ok0 + R"(, {"image": "img1.png", "light": [0, 0, 1], "view": [0, 0, 1]})")); },
                 {"samples[1]", "duplicate direction pair", "samples[0]"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "nope.png", "light": [0, 0, 1], "view": [0, 0, 1]})")); },
                 {"samples[0]", "nope.png", "does not exist"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img0.png", "lihgt": [0, 0, 1], "view": [0, 0, 1]})")); },
                 {"samples[0]", "unknown key 'lihgt'"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img0.png", "light": [0, 0], "view": [0, 0, 1]})")); },
                 {"samples[0].light", "3 numbers"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img0.png", "light": [0, 0, 1], "view": [0, 0, 1], "intensity": -1})")); },
                 {"samples[0]", "intensity"});
    expect_error([&] { Dataset::open(with_samples("")); }, {"non-empty"});
    test::write_file(dir / "manifest.json", R"({"format": "btf-manifest", "version": 2, "samples": []})");
    expect_error([&] { Dataset::open(dir / "manifest.json"); }, {"manifest.json", "version"});
    test::write_file(dir / "manifest.json", R"({"format": "btf-manifest", )");
    expect_error([&] { Dataset::open(dir / "manifest.json"); }, {"manifest.json", "not valid JSON"});
    // Found by the fuzzer (tests/fuzz): a mistyped "format" escaped as a JSON library exception.
    test::write_file(dir / "manifest.json", R"({"format": 1, "version": 1, "samples": [{"image": "img0.png", "light": [0, 0, 1], "view": [0, 0, 1]}]})");
    expect_error([&] { Dataset::open(dir / "manifest.json"); }, {"manifest.json", "\"format\" must be \"btf-manifest\""});
    test::write_file(dir / "manifest.json", R"({"format": "btf-manifest", "version": 4294967297, "samples": []})");
    expect_error([&] { Dataset::open(dir / "manifest.json"); }, {"manifest.json", "\"version\" must be 1"});
    // Found by the outside tester (issue 21): a number JSON cannot hold, an intensity whose inverse
    // overflows, a NUL inside an image name; each named with its file and field.
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img0.png", "light": [0, 0, 1e400], "view": [0, 0, 1]})")); },
                 {"manifest.json", "not valid JSON", "1e400"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img0.png", "light": [0, 0, 1], "view": [0, 0, 1], "intensity": 1e-320})")); },
                 {"samples[0]", "\"intensity\" must be a positive number between", "got 9.99"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img0.png", "light": [0, 0, 1], "view": [0, 0, 1], "intensity": [1, 1, 1e39]})")); },
                 {"samples[0]", "intensity", "got 1e+39"});
    expect_error([&] { Dataset::open(with_samples(R"({"image": "img\u0000.png", "light": [0, 0, 1], "view": [0, 0, 1]})")); },
                 {"samples[0]", "control character 0 at position 3"});
}

// A folder whose symbolic links loop is an error naming the folder, not the library's raw message.
TEST(BonnReader, ASymbolicLinkLoopIsAnErrorNamingTheFolder) {
    TempDir dir;
    test::write_bonn_dataset(dir / "data", kLights, kViews, 4, 4, PixelFormat::uint8, test::test_pattern);
    fs::create_directory_symlink(dir / "data" / "loop", dir / "data" / "loop");
    expect_error([&] { Dataset::open(dir / "data"); }, {(dir / "data").string(), "cannot list the dataset's files"});
}

// --- zip archives and image headers under hostile input (issue 21) ----------------------------

// Rewrites the uncompressed size that a zip's local and central headers declare for `member`.
void declare_size(const fs::path& archive, const std::string& member, uint32_t size) {
    std::string bytes;
    {
        std::ifstream in(archive, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    auto u16 = [&](std::size_t at) { return std::size_t(uint8_t(bytes[at])) | std::size_t(uint8_t(bytes[at + 1])) << 8; };
    auto put32 = [&](std::size_t at, uint32_t v) {
        for (int k = 0; k < 4; ++k) bytes[at + k] = char((v >> (8 * k)) & 0xff);
    };
    int patched = 0;
    for (std::size_t at = 0; at + 46 < bytes.size(); ++at) {
        if (bytes.compare(at, 4, "PK\x03\x04") == 0 && bytes.compare(at + 30, u16(at + 26), member) == 0 && u16(at + 26) == member.size())
            put32(at + 22, size), ++patched;
        if (bytes.compare(at, 4, "PK\x01\x02") == 0 && bytes.compare(at + 46, u16(at + 28), member) == 0 && u16(at + 28) == member.size())
            put32(at + 24, size), ++patched;
    }
    ASSERT_EQ(patched, 2) << member << " not found in " << archive;
    std::ofstream(archive, std::ios::binary) << bytes;
}

std::string file_bytes(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

std::size_t peak_rss_mib() {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return std::size_t(usage.ru_maxrss) / 1024;
}

// A member's declared size is a claim: a 2 KB archive declaring 200 MB for one image opens (within
// the limits), and reading it reports the truncation without allocating what was declared; one
// declaring 4 GB is refused when the archive is opened, naming the member and the limit.
TEST(ZipReader, DeclaredSizesAreClaimsNotAllocations) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(dir / "data", kLights, kViews, 4, 4, PixelFormat::uint8, test::test_pattern);
    test::zip_folder(dir / "data", dir / "claims.zip");
    const std::string member = fs::relative(files[3], dir / "data").generic_string();
    declare_size(dir / "claims.zip", member, 200'000'000u);
    const std::size_t rss_before = peak_rss_mib();
    const Dataset d = Dataset::open(dir / "claims.zip");
    std::size_t claimed = d.sample_count();
    for (std::size_t i = 0; i < d.sample_count(); ++i)
        if (d.display_name(i).ends_with(member)) claimed = i;
    ASSERT_LT(claimed, d.sample_count());
    expect_error([&] { d.read_image(claimed); }, {member, "truncated", "200000000 bytes its header declares"});
    EXPECT_LT(peak_rss_mib() - rss_before, 100u) << "the declared size must not be allocated";

    fs::copy_file(dir / "claims.zip", dir / "huge.zip");
    declare_size(dir / "huge.zip", member, 4'000'000'000u);
    expect_error([&] { Dataset::open(dir / "huge.zip"); }, {"huge.zip:" + member, "declares 4000000000 bytes", "limit of 1073741824"});
}

// A real bomb (one member of zeros, deflated ~1000:1) is refused from the archive's directory, before
// anything is inflated: here 64 MiB of zeros against limits scaled down to match (the defaults refuse
// a 2 MB archive expanding past 1 GiB the same way), and a member over the per-member limit.
TEST(ZipReader, ABombIsRefusedBeforeAnythingIsInflated) {
    TempDir dir;
    test::write_bonn_dataset(dir / "data", kLights, kViews, 4, 4, PixelFormat::uint8, test::test_pattern);
    test::write_file(dir / "data" / "padding.bin", std::string(std::size_t{64} << 20, '\0'));
    test::zip_folder(dir / "data", dir / "bomb.zip");
    EXPECT_LT(fs::file_size(dir / "bomb.zip"), std::uintmax_t{1} << 20);
    DatasetOptions options;
    options.archive.min_total_bytes = 16 << 20;
    const std::size_t rss_before = peak_rss_mib();
    expect_error([&] { Dataset::open(dir / "bomb.zip", options); }, {"bomb.zip", "bytes uncompressed", "times the archive's"});
    options.archive = {};
    options.archive.max_member_bytes = 1 << 20;
    expect_error([&] { Dataset::open(dir / "bomb.zip", options); }, {"bomb.zip:padding.bin", "declares 67108864 bytes"});
    EXPECT_LT(peak_rss_mib() - rss_before, 32u);
    EXPECT_NO_THROW(Dataset::open(dir / "bomb.zip"));  // within the defaults: 64 MiB is not a bomb
}

// The extension names the format and only that reader is tried: a PNG named .exr is an error, not
// found by trying every format. Sizes are checked on the header, before decoding.
TEST(ImageReader, TheExtensionNamesTheFormatAndTheHeaderIsCheckedFirst) {
    TempDir dir;
    write_image(dir / "real.png", Image(64, 32, 3, 0.25f), PixelFormat::uint8);
    fs::copy_file(dir / "real.png", dir / "named.exr");
    expect_error([&] { read_image_rgb(dir / "named.exr"); }, {"named.exr", "not a readable 'openexr' image"});
    const std::string png = file_bytes(dir / "real.png");
    const auto bytes = std::as_bytes(std::span(png));
    expect_error([&] { read_image_rgb(bytes, "member.exr"); }, {"member.exr", "not a readable 'openexr' image"});
    expect_error([&] { read_image_rgb(bytes, "member.xyz"); }, {"member.xyz", "'.xyz' is not an image format"});
    EXPECT_EQ(read_image_rgb(bytes, "member.png").width, 64u);
    const ImageHeader header = read_image_header(bytes, "member.png");
    EXPECT_EQ(std::make_pair(header.width, header.height), std::make_pair(64u, 32u));
    EXPECT_EQ(header.channels, 3u);
    EXPECT_EQ(header.pixel_type, "uint8");
    EXPECT_TRUE(header.integer());
    ReadImageOptions small;
    small.max_pixels = 1000;
    expect_error([&] { read_image_rgb(dir / "real.png", small); }, {"real.png", "64x32 (2048 pixels), over the limit of 1000"});
    ReadImageOptions sized;
    sized.expected_width = 32, sized.expected_height = 32;
    expect_error([&] { read_image_rgb(bytes, "member.png", sized); }, {"member.png", "image is 64x32 but the dataset's images are 32x32"});
}

// A format whose reader cannot read from memory goes through an unnamed temporary file: nothing
// appears in the temporary folder, before or after (the upload's bytes are never readable by name).
TEST(ImageReader, FileOnlyFormatsLeaveNothingInTheTemporaryFolder) {
    TempDir dir;
    write_image(dir / "picture.sgi", Image(8, 4, 3, 0.5f), PixelFormat::uint8);
    const std::string sgi = file_bytes(dir / "picture.sgi");
    fs::create_directories(dir / "tmp");
    const char* old = std::getenv("TMPDIR");
    const std::string saved = old ? old : "";
    ::setenv("TMPDIR", (dir / "tmp").c_str(), 1);
    const Image image = read_image_rgb(std::as_bytes(std::span(sgi)), "archive.zip:picture.sgi");
    EXPECT_TRUE(fs::is_empty(dir / "tmp"));
    expect_error([&] { read_image_rgb(std::as_bytes(std::span(sgi).first(20)), "archive.zip:cut.sgi"); }, {"archive.zip:cut.sgi"});
    EXPECT_TRUE(fs::is_empty(dir / "tmp"));
    if (old) ::setenv("TMPDIR", saved.c_str(), 1);
    else ::unsetenv("TMPDIR");
    EXPECT_EQ(image.width, 8u);
    EXPECT_NEAR(image.at(3, 2, 1), 0.5f, 1.0f / 255);

    // While it is open: no name in the folder, no link to it, private to its owner.
    const int fd = unnamed_temporary_file(dir / "tmp");
    ASSERT_GE(fd, 0) << std::strerror(errno);
    ASSERT_EQ(::write(fd, "bytes", 5), 5);
    struct stat st {};
    ASSERT_EQ(::fstat(fd, &st), 0);
    EXPECT_EQ(st.st_nlink, 0u);
    EXPECT_EQ(st.st_mode & 0777, 0600u);
    EXPECT_TRUE(fs::is_empty(dir / "tmp"));
    ::close(fd);
}

// Cancellation inside a read (issue 21: a 512 MiB image late in a zip ignored cancel for 88 s): the
// poll is asked while the pixels are decoded and while an archive member is read, and the read stops
// at the poll that says so. Counted: a read that is never cancelled is asked many times, one
// cancelled at its second poll throws btf::Cancelled after exactly two.
TEST(ImageReader, ACancelledReadStopsInsideTheDecodeAndTheMember) {
    TempDir dir;
    Image big(1024, 1024, 3);
    for (std::size_t i = 0; i < big.pixels.size(); ++i) big.pixels[i] = float((i * 2654435761u) % 1000) / 1000.0f;  // incompressible
    for (const char* name : {"big.exr", "big.png", "big.tif"}) {
        SCOPED_TRACE(name);
        write_image(dir / name, big, std::string(name).ends_with(".exr") ? PixelFormat::half : PixelFormat::uint16);
        int polls = 0;
        ReadImageOptions counting;
        counting.cancelled = [&] { return ++polls, false; };
        EXPECT_EQ(read_image_rgb(dir / name, counting).width, 1024u);
        EXPECT_GE(polls, 3) << "polled through the decode";
        int asked = 0;
        ReadImageOptions stopping;
        stopping.cancelled = [&] { return ++asked == 2; };
        EXPECT_THROW(read_image_rgb(dir / name, stopping), Cancelled);
        EXPECT_EQ(asked, 2) << "stopped at the poll that said so";
    }

    // From a zip, the member's pieces (1 MiB each) are polled too: cancelled at the first poll, the
    // read stops there, before the decode.
    const std::vector<Angles> lights = {{0, 0}, {30, 0}}, views = {{0, 0}};
    test::write_bonn_dataset(dir / "ds", lights, views, 1024, 1024, PixelFormat::uint16,
                             [](uint32_t x, uint32_t y, uint32_t c, std::size_t sample) {
                                 return float((((x * 73856093u) ^ (y * 19349663u) ^ (c * 83492791u)) + sample) % 1000) / 1000.0f;
                             });
    test::zip_folder(dir / "ds", dir / "ds.zip");
    const Dataset zipped = Dataset::open(dir / "ds.zip");
    int asked = 0;
    EXPECT_THROW(zipped.read_image(0, [&] { return ++asked == 1; }), Cancelled);
    EXPECT_EQ(asked, 1);
    EXPECT_EQ(zipped.read_image(0, [] { return false; }).width, 1024u);
}

}  // namespace
}  // namespace btf

namespace btf {
namespace {

// An EXR written as the UTIA database writes its HDR images: half floats, channels named as given
// (X, Y, Z for CIE XYZ), optionally with OpenEXR chromaticities.
void write_exr(const fs::path& file, uint32_t w, uint32_t h, const std::vector<std::string>& channels,
               const std::function<std::array<float, 3>(uint32_t, uint32_t)>& value, const float* chromaticities = nullptr) {
    OIIO::ImageSpec spec(int(w), int(h), 3, OIIO::TypeDesc::HALF);
    spec.channelnames = channels;
    if (chromaticities) spec.attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8), chromaticities);
    std::vector<float> pixels;
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const auto v = value(x, y);
            pixels.insert(pixels.end(), v.begin(), v.end());
        }
    fs::create_directories(file.parent_path());
    auto out = OIIO::ImageOutput::create(file.string());
    ASSERT_TRUE(out && out->open(file.string(), spec)) << OIIO::geterror();
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, pixels.data()));
    out->close();
}

// Known colours in CIE XYZ (D65) and their linear sRGB: the D65 white, the sRGB primaries (IEC 61966-2-1).
struct KnownColour {
    std::array<float, 3> xyz;
    std::array<double, 3> rgb;
};
const KnownColour kKnown[] = {{{0.95047f, 1.0f, 1.08883f}, {1, 1, 1}},
                              {{0.4124f, 0.2126f, 0.0193f}, {1, 0, 0}},
                              {{0.3576f, 0.7152f, 0.1192f}, {0, 1, 0}},
                              {{0.1805f, 0.0722f, 0.9505f}, {0, 0, 1}},
                              {{9.5047f, 10.0f, 10.8883f}, {10, 10, 10}}};  // HDR: ten times the white

TEST(ImageReader, CieXyzImagesBecomeLinearSrgbWhereTheFileSaysSo) {
    TempDir dir;
    const auto colour = [](uint32_t x, uint32_t) { return kKnown[x].xyz; };
    write_exr(dir / "named.exr", 5, 1, {"X", "Y", "Z"}, colour);
    const float xyz_primaries[8] = {1, 0, 0, 1, 0, 0, 1.0f / 3, 1.0f / 3};
    write_exr(dir / "chromaticities.exr", 5, 1, {"R", "G", "B"}, colour, xyz_primaries);
    write_exr(dir / "silent.exr", 5, 1, {"R", "G", "B"}, colour);
    for (const char* name : {"named.exr", "chromaticities.exr"}) {
        const ImageHeader header = read_image_header(dir / name);
        EXPECT_TRUE(header.xyz) << name;
        EXPECT_EQ(header.colour_space, "CIE XYZ") << name;
        const Image image = read_image_rgb(dir / name);
        for (uint32_t x = 0; x < 5; ++x)
            for (uint32_t c = 0; c < 3; ++c)  // half floats: 3 significant digits
                EXPECT_NEAR(image.at(x, 0, c), kKnown[x].rgb[c], 2e-3 * (1 + kKnown[x].rgb[c])) << name << " colour " << x << " channel " << c;
    }
    // A file that says nothing is RGB unless told; told xyz, it is converted; a file that says XYZ read as rgb is not.
    EXPECT_FALSE(read_image_header(dir / "silent.exr").xyz);
    EXPECT_NEAR(read_image_rgb(dir / "silent.exr").at(1, 0, 0), 0.4124, 1e-3);
    ReadImageOptions as_xyz;
    as_xyz.colours = Colours::xyz;
    EXPECT_NEAR(read_image_rgb(dir / "silent.exr", as_xyz).at(1, 0, 0), 1.0, 2e-3);
    ReadImageOptions as_rgb;
    as_rgb.colours = Colours::rgb;
    EXPECT_NEAR(read_image_rgb(dir / "named.exr", as_rgb).at(1, 0, 1), 0.2126, 1e-3);
    EXPECT_EQ(parse_colours("xyz"), Colours::xyz);
    EXPECT_EQ(parse_colours("XYZ"), std::nullopt);
}

// The UTIA database's layout (btf.utia.cas.cz, "Data description"): folders tvTTT_pvPPP, images
// tlTTT_plPPP_tvTTT_pvPPP.exr in CIE XYZ (D65), half floats; the Bonn reader takes its names.
TEST(UtiaLayout, AnXyzExrFolderIsReadAsLinearRgbAndDescribedSo) {
    TempDir dir;
    for (const Angles& v : kViews)
        for (const Angles& l : kLights) {
            char folder[32], file[64];
            std::snprintf(folder, sizeof folder, "tv%03d_pv%03d", int(v.theta_deg), int(v.phi_deg));
            std::snprintf(file, sizeof file, "tl%03d_pl%03d_tv%03d_pv%03d.exr", int(l.theta_deg), int(l.phi_deg), int(v.theta_deg), int(v.phi_deg));
            write_exr(dir / "utia" / folder / file, 5, 2, {"X", "Y", "Z"}, [](uint32_t x, uint32_t) { return kKnown[x].xyz; });
        }
    const Dataset dataset = Dataset::open(dir / "utia");
    EXPECT_EQ(dataset.sample_count(), kLights.size() * kViews.size());
    const Image first = dataset.read_image(0);
    EXPECT_NEAR(first.at(4, 1, 2), 10.0, 0.05);  // the HDR white, whole
    EXPECT_NEAR(first.at(3, 0, 2), 1.0, 2e-3);   // blue
    const auto described = test::run_command("'" + (test::cli_dir() / "btf-ingest").string() + "' --describe '" + (dir / "utia").string() + "'");
    ASSERT_EQ(described.exit_code, 0) << described.output;
    EXPECT_THAT(described.output, HasSubstr("colour space \"CIE XYZ\""));
    EXPECT_THAT(described.output, HasSubstr("read as CIE XYZ, converted to linear sRGB"));
    const auto forced = test::run_command("'" + (test::cli_dir() / "btf-ingest").string() + "' --describe --color-space rgb '" + (dir / "utia").string() + "'");
    ASSERT_EQ(forced.exit_code, 0) << forced.output;
    EXPECT_THAT(forced.output, HasSubstr("read as RGB (--color-space)"));
    const auto bad = test::run_command("'" + (test::cli_dir() / "btf-ingest").string() + "' --describe --color-space lab '" + (dir / "utia").string() + "'");
    EXPECT_EQ(bad.exit_code, 2);
    EXPECT_THAT(bad.output, HasSubstr("--color-space must be auto, rgb or xyz"));
    // And it fits: btf-fit reads it the same way (a short fit, to its end).
    const auto fit = test::run_command("'" + (test::cli_dir() / "btf-fit").string() + "' '" + (dir / "utia").string() + "' -o '" +
                                       (dir / "utia.btfm").string() + "' --cache '" + (dir / "cache").string() +
                                       "' --lobes 2 --modes 1 --iterations 3 --coarsest-iterations 30 --subsample-iterations 0");
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    EXPECT_TRUE(fs::exists(dir / "utia.btfm.report" / "sample_0_measured.exr")) << fit.output;
}

// Every EXIF orientation: the stored image's first pixel and its first row land where the EXIF
// definitions put them (TIFF files written with each Orientation; stored 3 x 2, pixel value = its
// stored index + 1).
TEST(ImageReader, TheFileOrientationIsAppliedAsExifDefinesIt) {
    TempDir dir;
    // Per orientation: the displayed corner of stored pixel (0, 0) and of stored (2, 0), the end of
    // stored row 0 (x, y in the displayed image, which is 2 x 3 for 5 to 8).
    struct Expected {
        int orientation;
        std::array<uint32_t, 2> first, row_end;
    };
    const std::vector<Expected> table = {
        {1, {0, 0}, {2, 0}},  // row 0 is the top, column 0 the left
        {2, {2, 0}, {0, 0}},  // top, right
        {3, {2, 1}, {0, 1}},  // bottom, right
        {4, {0, 1}, {2, 1}},  // bottom, left
        {5, {0, 0}, {0, 2}},  // left, top
        {6, {1, 0}, {1, 2}},  // right, top
        {7, {1, 2}, {1, 0}},  // right, bottom
        {8, {0, 2}, {0, 0}},  // left, bottom
    };
    for (const Expected& e : table) {
        SCOPED_TRACE(e.orientation);
        const fs::path file = dir / ("o" + std::to_string(e.orientation) + ".tif");
        OIIO::ImageSpec spec(3, 2, 3, OIIO::TypeDesc::FLOAT);
        spec.attribute("Orientation", e.orientation);
        std::vector<float> pixels(18);
        for (std::size_t i = 0; i < 6; ++i) pixels[i * 3] = pixels[i * 3 + 1] = pixels[i * 3 + 2] = float(i + 1);
        auto out = OIIO::ImageOutput::create(file.string());
        ASSERT_TRUE(out && out->open(file.string(), spec) && out->write_image(OIIO::TypeDesc::FLOAT, pixels.data()) && out->close());
        const Image image = read_image_rgb(file);
        const bool turned = e.orientation >= 5;
        EXPECT_EQ(image.width, turned ? 2u : 3u);
        EXPECT_EQ(image.height, turned ? 3u : 2u);
        const ImageHeader header = read_image_header(file);
        EXPECT_EQ(header.width, image.width);
        EXPECT_EQ(header.height, image.height);
        EXPECT_EQ(image.at(e.first[0], e.first[1], 0), 1.0f);
        EXPECT_EQ(image.at(e.row_end[0], e.row_end[1], 0), 3.0f);
    }
}

// A Radiance .hdr with uncompressed RGBE pixels, its resolution line as given ("+X 3 -Y 2": three
// columns stored left to right, each top to bottom, as ATRIUM's images are); pixels in stored order.
void write_radiance(const fs::path& file, const std::string& resolution, const std::vector<std::array<float, 3>>& stored) {
    std::string bytes = "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + resolution + "\n";
    for (const auto& rgb : stored) {
        const float largest = std::max({rgb[0], rgb[1], rgb[2]});
        int exponent = 0;
        const float scale = largest > 0 ? std::frexp(largest, &exponent) * 256.0f / largest : 0.0f;
        for (float c : rgb) bytes += char(static_cast<unsigned char>(c * scale));
        bytes += char(static_cast<unsigned char>(largest > 0 ? exponent + 128 : 0));
    }
    fs::create_directories(file.parent_path());
    test::write_file(file, bytes);
}

// ATRIUM's layout: a zip of "tlTTT plPPP tvTTT pvPPP.hdr" Radiance files whose pixels are stored
// column by column ("+X W -Y H"). Read as the Radiance format defines it (btf-extractor instead
// rewrites the line to "-Y H +X W" and flips the rows: a quarter turn from it), and fitted end to end.
TEST(AtriumLayout, AZipOfColumnMajorRadianceFilesIsReadAsDisplayedAndFits) {
    TempDir dir;
    const uint32_t w = 5, h = 3;  // not square: a transposed read cannot pass
    // Displayed value of (x, y) in sample s: red grows to the right, green downwards, blue with s.
    auto value = [](uint32_t x, uint32_t y, std::size_t s) {
        return std::array<float, 3>{0.125f * float(x + 1), 0.25f * float(y + 1), 0.0625f * float(s + 1)};
    };
    std::size_t s = 0;
    for (const Angles& v : kViews)
        for (const Angles& l : kLights) {
            char file[64];
            std::snprintf(file, sizeof file, "tl%03d pl%03d tv%03d pv%03d.hdr", int(l.theta_deg), int(l.phi_deg), int(v.theta_deg),
                          int(v.phi_deg));
            std::vector<std::array<float, 3>> stored;
            for (uint32_t x = 0; x < w; ++x)
                for (uint32_t y = 0; y < h; ++y) stored.push_back(value(x, y, s));
            write_radiance(dir / "CEILING_HDR" / file, "+X " + std::to_string(w) + " -Y " + std::to_string(h), stored);
            ++s;
        }
    test::zip_folder(dir / "CEILING_HDR", dir / "CEILING_HDR.zip");
    const Dataset dataset = Dataset::open(dir / "CEILING_HDR.zip");
    ASSERT_EQ(dataset.width(), w);
    ASSERT_EQ(dataset.height(), h);
    ASSERT_EQ(dataset.sample_count(), kLights.size() * kViews.size());
    // Its names' directions are Bonn's (theta from the normal, phi from x towards y, degrees).
    for (std::size_t i = 0; i < dataset.sample_count(); ++i) {
        const Angles light = kLights[i % kLights.size()], view = kViews[i / kLights.size()];
        EXPECT_NEAR(glm::length(dataset.light_of(i) - direction_from_angles(light)), 0.0, 1e-9) << i;
        EXPECT_NEAR(glm::length(dataset.view_of(i) - direction_from_angles(view)), 0.0, 1e-9) << i;
    }
    EXPECT_NEAR(dataset.light_of(1).x, std::sin(M_PI / 6), 1e-9);  // (30, 0): towards +x
    for (std::size_t i = 0; i < dataset.sample_count(); ++i) {
        const Image image = dataset.read_image(i);
        for (uint32_t y = 0; y < h; ++y)
            for (uint32_t x = 0; x < w; ++x)
                for (uint32_t c = 0; c < 3; ++c)
                    ASSERT_NEAR(image.at(x, y, c), value(x, y, i)[c], 1e-6) << "sample " << i << " (" << x << ", " << y << ")";
    }
    const auto fit = test::run_command("'" + (test::cli_dir() / "btf-fit").string() + "' '" + (dir / "CEILING_HDR.zip").string() +
                                       "' -o '" + (dir / "atrium.btfm").string() + "' --cache '" + (dir / "cache").string() +
                                       "' --lobes 2 --modes 1 --iterations 3 --coarsest-iterations 30 --subsample-iterations 0");
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    EXPECT_THAT(fit.output, HasSubstr("5x3 texels"));
}

}  // namespace
}  // namespace btf
