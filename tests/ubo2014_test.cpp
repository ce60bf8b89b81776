// The UBO2014 .btf reader (compute/data/ubo2014_btf.h) on files written in the real layout by
// tests/ubo2014_writer.h: every variant decodes to the values the factors encode; truncated and
// corrupt files are refused with the offset and the field; the level store and --describe take them.
#include <cmath>
#include <cstring>
#include <fstream>

#include <gtest/gtest.h>

#include "data/dataset.h"
#include "data/dataset_description.h"
#include "data/level_store.h"
#include "data/ubo2014_btf.h"
#include "test_support.h"
#include "ubo2014_writer.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using test::error_of;
using test::TempDir;
using test::Ubo2014Spec;
using test::Ubo2014Written;
using test::write_file;

std::string read_all(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Every sample of `file` against what the spec's factors encode: one at a time and in one batch.
void expect_decodes_to_source(const Ubo2014Spec& spec, const Ubo2014Written& written, const fs::path& file) {
    const Ubo2014Spec full = test::with_default_directions(spec);
    const Dataset d = Dataset::open(file);
    ASSERT_EQ(d.format(), DatasetFormat::ubo2014);
    ASSERT_EQ(d.width(), spec.width);
    ASSERT_EQ(d.height(), spec.height);
    ASSERT_EQ(d.lights().size(), full.lights.size());
    ASSERT_EQ(d.views().size(), full.views.size());
    ASSERT_TRUE(d.is_grid());
    std::vector<Image> batch(d.sample_count());
    d.read_images(0, d.sample_count(), 2, {}, [&](std::size_t s, Image& image) { batch[s] = std::move(image); });
    double worst = 0;
    for (std::size_t s = 0; s < d.sample_count(); ++s) {
        const std::vector<double> expected = test::ubo2014_expected_image(spec, written, s);
        const Image one = d.read_image(s);
        ASSERT_EQ(one.pixels.size(), expected.size());
        for (std::size_t i = 0; i < expected.size(); ++i) {
            // The reader multiplies the factors in float: a few float epsilons of the terms' size.
            const double tolerance = 2e-6 + 2e-6 * std::abs(expected[i]);
            ASSERT_NEAR(one.pixels[i], expected[i], tolerance) << spec.signature << " sample " << s << " value " << i;
            ASSERT_EQ(one.pixels[i], batch[s].pixels[i]) << "batch and single decode differ, sample " << s;
            worst = std::max(worst, std::abs(double(one.pixels[i]) - expected[i]));
        }
    }
    ::testing::Test::RecordProperty("worst_error_" + spec.signature, std::to_string(worst));
}

struct Variant {
    const char* name;
    Ubo2014Spec spec;
};

std::vector<Variant> variants() {
    std::vector<Variant> out;
    for (int model : {0, 1, 3, 4, 9, 10, 11, 12}) {
        Ubo2014Spec s;
        s.colour_model = model;
        s.seed = uint64_t(model) + 10;
        out.push_back({"DFMF08FCR half, colour model", s});
    }
    Ubo2014Spec s;
    s.signature = "DFMF08FC", s.scalar_bytes = 4, s.colour_model = 11, s.components = {4, 2, 2};
    out.push_back({"DFMF08FC float, no rotations", s});
    s = {};
    s.scalar_bytes = 8, s.colour_model = 1, s.spatial_first = true, s.rotations = 2;
    out.push_back({"DFMF08FCR double, spatial factor first, rotations", s});
    s = {};
    s.meta_version = 1, s.cosine_in_file = false;  // version 1 has no cosine flag: not in the values
    out.push_back({"DFMF meta version 1", s});
    s = {};
    s.meta_version = 3, s.cosine_in_file = false, s.width = 7, s.height = 3;
    s.lights = {{0.1f, 0.2f}, {0.5f, 1.5f}, {0.9f, 3.0f}, {1.2f, 5.0f}};
    s.views = {{0.3f, 0.0f}, {1.0f, 4.0f}};
    out.push_back({"DFMF meta version 3, 4 lights x 2 views, 7x3", s});
    s = {};
    s.signature = "FMF12FCER", s.log_values = true, s.height_map_width = 3, s.height_map_height = 2, s.components = {5};
    out.push_back({"FMF12FCER half, range reduction, height map", s});
    s = {};
    s.signature = "FMF12FCE", s.fmf_header_version = 1, s.scalar_bytes = 4, s.components = {2};
    out.push_back({"FMF12FCE float, header version 1", s});
    s = {};
    s.signature = "FMF06FC", s.scalar_bytes = 4, s.components = {3};
    out.push_back({"FMF06FC float", s});
    s = {};
    s.signature = "FMF06FCR", s.scalar_bytes = 8, s.components = {4}, s.rotations = 1, s.cosine_in_file = false;
    out.push_back({"FMF06FCR double, cosine not in the file", s});
    return out;
}

TEST(Ubo2014Reader, EveryVariantDecodesToTheValuesItsFactorsEncode) {
    TempDir dir;
    for (const Variant& v : variants()) {
        SCOPED_TRACE(std::string(v.name) + " " + std::to_string(v.spec.colour_model));
        const fs::path file = dir.path() / (v.spec.signature + "-" + std::to_string(v.spec.seed) + ".btf");
        const Ubo2014Written written = test::write_ubo2014(v.spec, file);
        EXPECT_EQ(fs::file_size(file), written.bytes);
        expect_decodes_to_source(v.spec, written, file);
    }
}

TEST(Ubo2014Reader, DirectionsAreTheFileAnglesInTheTangentFrame) {
    TempDir dir;
    Ubo2014Spec spec;
    spec.lights = {{0.0f, 0.0f}, {0.5f, 1.0f}, {1.2f, 4.0f}};
    spec.views = {{0.25f, 2.0f}, {1.5f, 6.0f}};
    const fs::path file = dir.path() / "d.btf";
    test::write_ubo2014(spec, file);
    const Dataset d = Dataset::open(file);
    auto expect_direction = [](const Vec3& got, std::pair<float, float> angles) {
        const double t = double(angles.first), p = double(angles.second);
        EXPECT_NEAR(got.x, std::sin(t) * std::cos(p), 1e-6);
        EXPECT_NEAR(got.y, std::sin(t) * std::sin(p), 1e-6);
        EXPECT_NEAR(got.z, std::cos(t), 1e-6);
    };
    for (std::size_t i = 0; i < spec.lights.size(); ++i) expect_direction(d.lights()[i], spec.lights[i]);
    for (std::size_t i = 0; i < spec.views.size(); ++i) expect_direction(d.views()[i], spec.views[i]);
    // sample = view * lights + light, the matrix's row order.
    EXPECT_EQ(d.samples()[4].light, 1u);
    EXPECT_EQ(d.samples()[4].view, 1u);
}

TEST(Ubo2014Reader, ATruncatedFileNamesTheOffsetAndTheFieldItEndsIn) {
    TempDir dir;
    for (const char* signature : {"DFMF08FCR", "FMF12FCER"}) {
        Ubo2014Spec spec;
        spec.signature = signature;
        spec.height_map_width = 2, spec.height_map_height = 2, spec.rotations = 1;
        const fs::path whole = dir.path() / "whole.btf";
        const Ubo2014Written w = test::write_ubo2014(spec, whole);
        const std::string bytes = read_all(whole);
        const fs::path cut = dir.path() / "cut.btf";
        for (std::size_t i = 0; i < w.fields.size(); ++i) {
            const auto& [field, offset] = w.fields[i];
            const uint64_t next = i + 1 < w.fields.size() ? w.fields[i + 1].second : w.bytes;
            // The file ends where the field starts, and inside it where it has more than one byte.
            for (uint64_t end : {offset, offset + 1}) {
                if (end == next) continue;
                SCOPED_TRACE(field + " cut at " + std::to_string(end));
                write_file(cut, bytes.substr(0, end));
                const std::string message = error_of([&] { Dataset::open(cut); });
                EXPECT_NE(message.find(cut.string()), std::string::npos) << message;
                EXPECT_NE(message.find("truncated"), std::string::npos) << message;
                EXPECT_NE(message.find(field), std::string::npos) << message;
                EXPECT_NE(message.find("at byte " + std::to_string(offset)), std::string::npos) << message;
            }
        }
    }
}

// Writes `spec` with bytes at `offset` replaced by `patch`, or appended when offset is npos.
fs::path patched(const fs::path& dir, const Ubo2014Spec& spec, const std::string& field, std::size_t delta,
                 const std::string& patch, Ubo2014Written* written = nullptr) {
    const fs::path file = dir / "patched.btf";
    const Ubo2014Written w = test::write_ubo2014(spec, file);
    std::string bytes = read_all(file);
    if (field.empty()) {
        bytes += patch;
    } else {
        std::size_t at = std::string::npos;
        for (const auto& [name, offset] : w.fields)
            if (name == field) at = offset + delta;
        EXPECT_NE(at, std::string::npos) << field;
        bytes.replace(at, patch.size(), patch);
    }
    write_file(file, bytes);
    if (written) *written = w;
    return file;
}

template <class T>
std::string as_bytes(T value) {
    return std::string(reinterpret_cast<const char*>(&value), sizeof value);
}

TEST(Ubo2014Reader, ACorruptFileNamesTheFieldAndWhatIsWrong) {
    TempDir dir;
    Ubo2014Spec dfmf;
    Ubo2014Spec fmf;
    fmf.signature = "FMF12FCER";
    struct Case {
        const Ubo2014Spec* spec;
        std::string field;
        std::size_t delta;
        std::string patch;
        std::vector<std::string> expected;
    };
    const std::vector<Case> cases = {
        {&dfmf, "meta block size", 0, as_bytes(uint32_t{1000}), {"byte 10", "meta block size", "says 1000 bytes"}},
        {&dfmf, "view 1 light count", 0, as_bytes(uint32_t{2}), {"view 1 light count", "2 lights, but view 0 has 3"}},
        {&dfmf, "view 0 theta", 0, as_bytes(2.0f), {"view 0", "below the horizon"}},
        {&dfmf, "view 0 theta", 0, as_bytes(std::nanf("")), {"view 0", "not a number"}},
        {&dfmf, "width", 0, as_bytes(uint32_t{0}), {"width and height", "0x4"}},
        {&dfmf, "DFMF colour model", 0, as_bytes(int32_t{2}), {"DFMF colour model", "2 has no conversion"}},
        {&dfmf, "channel 1 scalar size", 0, std::string(1, '\3'), {"channel 1 scalar size", "3 is not a scalar size"}},
        {&dfmf, "channel 2 rows", 0, as_bytes(uint32_t{8}), {"channel 2 rows and columns", "8 x 20", "need 9 x 20"}},
        {&fmf, "FMF component count (repeated)", 0, as_bytes(uint32_t{7}), {"(repeated)", "7, but the first count says 3"}},
        {&dfmf, "", 0, std::string(5, 'x'), {"end of the last matrix", "5 more bytes follow"}},
    };
    for (std::size_t i = 0; i < cases.size(); ++i) {
        const Case& c = cases[i];
        SCOPED_TRACE(c.expected.front());
        const fs::path file = patched(dir.path(), *c.spec, c.field, c.delta, c.patch);
        const std::string message = error_of([&] { Dataset::open(file); });
        EXPECT_NE(message.find(file.string()), std::string::npos) << message;
        EXPECT_NE(message.find("byte "), std::string::npos) << message;
        for (const std::string& e : c.expected) EXPECT_NE(message.find(e), std::string::npos) << message;
    }
    // Signatures: one this reader does not know, and PVF, which it names.
    const fs::path unknown = dir.path() / "unknown.btf";
    write_file(unknown, "!QQQ12345678 and more");
    EXPECT_NE(error_of([&] { Dataset::open(unknown); }).find("is not one this reader knows"), std::string::npos);
    Ubo2014Spec pvf;
    const fs::path pvf_file = patched(dir.path(), pvf, "", 0, "");
    std::string bytes = read_all(pvf_file);
    bytes.replace(0, 10, "!PVF06FCR");  // shifts the rest by one: the signature is refused first
    write_file(pvf_file, bytes);
    EXPECT_NE(error_of([&] { Dataset::open(pvf_file); }).find("per-view factorisation (PVF)"), std::string::npos);
    // A value that decodes to infinity is named by its sample and texel when the images are read.
    Ubo2014Written w;
    const fs::path inf = patched(dir.path(), dfmf, "channel 0 SxV", 2 * 3 * 7, as_bytes(uint16_t{0x7c00}), &w);
    const Dataset d = Dataset::open(inf);
    const std::string message = error_of([&] { d.read_image(0); });
    EXPECT_NE(message.find("texel (2, 1) channel"), std::string::npos) << message;
    EXPECT_NE(message.find("not a finite value"), std::string::npos) << message;
}

TEST(Ubo2014Reader, TheLevelStoreHoldsTheDecodedImagesAndIsKeyedByTheFile) {
    TempDir dir;
    Ubo2014Spec spec;
    spec.width = 9, spec.height = 6, spec.colour_model = 11;
    const fs::path file = dir.path() / "m.btf";
    test::write_ubo2014(spec, file);
    const Dataset d = Dataset::open(file);
    StoreOptions options;
    options.precision = Precision::fp32;
    options.memory_budget_bytes = 1;  // one image per chunk: the batch path at its smallest
    const LevelStore store = LevelStore::build(d, dir.path() / "store", options);
    ASSERT_EQ(store.sample_count(), d.sample_count());
    for (std::size_t s = 0; s < d.sample_count(); ++s) {
        const Image stored = store.sample_image(0, s), direct = d.read_image(s);
        ASSERT_EQ(stored.pixels, direct.pixels) << s;
        EXPECT_NEAR(glm::length(store.sample_lights()[s] - d.light_of(s)), 0.0, 1e-6);
    }
    EXPECT_GT(store.level_count(), 3u);
    // The key follows the file's bytes.
    const std::string key = LevelStore::content_key(d, options);
    std::string bytes = read_all(file);
    bytes[bytes.size() - 1] = char(bytes[bytes.size() - 1] ^ 1);
    write_file(file, bytes);
    EXPECT_NE(LevelStore::content_key(Dataset::open(file), options), key);
}

TEST(Ubo2014Reader, DescribeSaysWhatTheFileIs) {
    TempDir dir;
    Ubo2014Spec spec;
    spec.colour_model = 11, spec.cosine_in_file = false;
    const fs::path file = dir.path() / "wool.btf";
    test::write_ubo2014(spec, file);
    const DatasetDescription desc = describe_dataset(Dataset::open(file), 1);
    EXPECT_EQ(desc.layout, "ubo2014 btf");
    EXPECT_EQ(desc.images, 9u);
    EXPECT_EQ(desc.first_image.pixel_type, "half");
    const std::string text = describe_text(desc);
    for (const char* expected : {"!DFMF08FCR", "colour model 11 (log Y, U/Y, V/Y)", "3/2/1 components per channel",
                                 "the reader multiplies it in", "ubo2014 btf"})
        EXPECT_NE(text.find(expected), std::string::npos) << expected << "\n" << text;
    EXPECT_GT(desc.channels[0].min, 0.0);
}

}  // namespace
}  // namespace btf
