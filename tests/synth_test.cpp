// The synthetic BTF: determinism, plausible values, the physics it claims (shadowing, grazing light,
// anisotropy), the Bonn writer and the btf-synth command.
#include "synth/synth.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>

#include <glm/geometric.hpp>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "data/bonn_layout.h"
#include "data/dataset.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;

const Vec3 kUp(0, 0, 1);

Vec3 dir(double theta, double phi) { return direction_from_angles({theta, phi}); }

double mean(const Image& image) {
    double sum = 0;
    for (float v : image.pixels) sum += double{v};
    return sum / static_cast<double>(image.pixels.size());
}

double luminance(const Image& image, uint32_t x, uint32_t y) {
    return (double{image.at(x, y, 0)} + double{image.at(x, y, 1)} + double{image.at(x, y, 2)}) / 3.0;
}

SynthMaterial material(const std::string& preset, uint32_t size = 32, uint64_t seed = 1) {
    return SynthMaterial::create({preset, size, size, seed});
}

// Expects `body` to throw btf::Error whose message contains every one of `parts`.
template <class F>
void expect_error(F&& body, std::initializer_list<std::string> parts) {
    try {
        body();
        ADD_FAILURE() << "no btf::Error thrown";
    } catch (const Error& e) {
        for (const std::string& part : parts) EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
}

std::size_t count_files(const fs::path& dir, const std::string& extension) {
    std::size_t n = 0;
    for (const auto& entry : fs::recursive_directory_iterator(dir))
        if (entry.is_regular_file() && entry.path().extension() == extension) ++n;
    return n;
}

TEST(Synth, PresetsAreListedAndDescribed) {
    const std::vector<std::string> names = synth_presets();
    for (const char* expected : {"corduroy", "weave", "bumps", "brushed-metal"})
        EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
    for (const std::string& name : names) EXPECT_FALSE(synth_preset_summary(name).empty()) << name;
}

TEST(Synth, SameSeedGivesIdenticalPixelsAndAnotherSeedDifferentOnes) {
    for (const std::string& preset : synth_presets()) {
        const Vec3 light = dir(45, 30), view = dir(30, 200);
        const Image a = material(preset, 24, 7).render(light, view, 2);
        const Image b = material(preset, 24, 7).render(light, view, 1);
        const Image c = material(preset, 24, 8).render(light, view);
        EXPECT_EQ(a.pixels, b.pixels) << preset;
        EXPECT_NE(a.pixels, c.pixels) << preset;
    }
}

TEST(Synth, EvaluateRenderAndRenderViewAgree) {
    const SynthMaterial m = material("weave", 16);
    const std::vector<Vec3> lights = {dir(0, 0), dir(60, 45), dir(75, 300)};
    const Vec3 view = dir(45, 120);
    std::size_t seen = 0;
    m.render_view(view, lights, [&](std::size_t li, const Image& image) {
        EXPECT_EQ(image.pixels, m.render(lights[li], view).pixels) << "light " << li;
        for (uint32_t y = 0; y < m.height(); y += 5)
            for (uint32_t x = 0; x < m.width(); x += 3) {
                const Vec3 v = m.evaluate(x, y, lights[li], view);
                for (uint32_t c = 0; c < 3; ++c) EXPECT_EQ(image.at(x, y, c), static_cast<float>(v[static_cast<int>(c)]));
            }
        ++seen;
    });
    EXPECT_EQ(seen, lights.size());
}

// Every preset over a spread of Bonn pairs: finite, non-negative, mostly within [0, 1], and a
// texture (not a constant) at an ordinary light and view.
TEST(Synth, EveryPresetRendersFiniteValuesMostlyInUnitRangeWithSpatialVariation) {
    const DirectionSet bonn = DirectionSet::bonn81();
    for (const std::string& preset : synth_presets()) {
        const SynthMaterial m = material(preset);
        std::size_t total = 0, above_one = 0;
        for (std::size_t vi = 0; vi < bonn.size(); vi += 4)
            for (std::size_t li = 0; li < bonn.size(); li += 5) {
                for (float v : m.render(bonn[li], bonn[vi]).pixels) {
                    ASSERT_TRUE(std::isfinite(v)) << preset;
                    ASSERT_GE(v, 0.0f) << preset;
                    ++total;
                    above_one += v > 1.0f;
                }
            }
        EXPECT_LT(static_cast<double>(above_one) / static_cast<double>(total), 0.02) << preset;

        const Image image = m.render(dir(45, 30), dir(15, 200));
        double sum = 0, sum2 = 0;
        for (uint32_t y = 0; y < m.height(); ++y)
            for (uint32_t x = 0; x < m.width(); ++x) {
                const double l = luminance(image, x, y);
                sum += l;
                sum2 += l * l;
            }
        const double n = static_cast<double>(image.texel_count()), mu = sum / n;
        const double sigma = std::sqrt(std::max(0.0, sum2 / n - mu * mu));
        EXPECT_GT(mu, 0.02) << preset;
        EXPECT_GT(sigma / mu, 0.05) << preset << ": hardly any spatial variation";
    }
}

// A measured BTF includes the cosine of the light angle: the mean over texels (and azimuths) falls
// toward 0 as the light goes to the horizon, and is 0 below it.
TEST(Synth, RadianceVanishesAsTheLightGoesToGrazing) {
    for (const std::string& preset : synth_presets()) {
        const SynthMaterial m = material(preset, 24);
        auto mean_at = [&](double theta) {
            double sum = 0;
            for (int k = 0; k < 8; ++k) sum += mean(m.render(dir(theta, 45.0 * k), kUp));
            return sum / 8;
        };
        const double normal = mean_at(0), at60 = mean_at(60), at85 = mean_at(85), at89_9 = mean_at(89.9);
        EXPECT_GT(normal, at60) << preset;
        EXPECT_GT(at60, at85) << preset;
        EXPECT_GT(at85, at89_9) << preset;
        EXPECT_LT(at89_9, 0.02 * normal) << preset;
        EXPECT_EQ(mean(m.render(Vec3(0.6, 0.8, 0.0), kUp)), 0.0) << preset;
        EXPECT_EQ(mean(m.render(kUp, Vec3(0.0, 0.6, -0.8))), 0.0) << preset;
    }
}

// Shadowing: seen from straight above (so each texel shows its own centre), texels whose normal
// faces a grazing light but that are far darker than their Lambertian term are shadowed. A light at
// the zenith shadows nothing; a grazing one across ridges or threads shadows many such texels, and
// leaves many more texels dark than normal light does.
TEST(Synth, SelfShadowingDarkensTexelsFacingAGrazingLight) {
    for (const std::string preset : {"corduroy", "weave"}) {
        const SynthMaterial m = material(preset);
        auto count = [&](const Vec3& light, std::size_t& facing, std::size_t& shadowed, std::size_t& dark) {
            const Image image = m.render(light, kUp);
            facing = shadowed = dark = 0;
            for (uint32_t y = 0; y < m.height(); ++y)
                for (uint32_t x = 0; x < m.width(); ++x) {
                    const SynthSurface s = m.surface(x, y);
                    const double cosine = glm::dot(s.normal, light);
                    const double lambert = (s.albedo.x + s.albedo.y + s.albedo.z) / 3.0 * cosine;
                    const double value = luminance(image, x, y);
                    dark += value < 0.02;
                    if (cosine > 0.3) {
                        ++facing;
                        shadowed += value < 0.2 * lambert;
                    }
                }
        };
        std::size_t facing = 0, shadowed = 0, dark_normal = 0, dark_grazing = 0;
        count(kUp, facing, shadowed, dark_normal);
        EXPECT_EQ(shadowed, 0u) << preset;
        count(dir(75, 0), facing, shadowed, dark_grazing);
        ASSERT_GT(facing, 100u) << preset;
        EXPECT_GT(shadowed, facing / 10) << preset << ": " << shadowed << " of " << facing << " facing texels shadowed";
        EXPECT_GT(dark_grazing, dark_normal + m.width() * m.height() / 10) << preset;
    }
}

// Brushed along x: the lobe is narrow along the brushing and wide across it, so an off-specular
// pair whose half vector tilts along x reflects far less than the same pair rotated by 90 degrees.
TEST(Synth, BrushedMetalIsAnisotropic) {
    const SynthMaterial m = material("brushed-metal");
    const double along = mean(m.render(dir(45, 0), dir(15, 180)));
    const double across = mean(m.render(dir(45, 90), dir(15, 270)));
    EXPECT_GT(across, 3.0 * along) << "along " << along << ", across " << across;
}

// Parallax and masking: an oblique view across the corduroy ridges sees the pattern shifted and the
// grooves (dark backing) hidden behind the ridges, so fewer texels show the backing and the row
// profile is no longer the one seen from above.
TEST(Synth, ObliqueViewsShowParallaxAndMasking) {
    const SynthMaterial m = material("corduroy");
    const Image above = m.render(kUp, kUp), oblique = m.render(kUp, dir(60, 0));
    std::size_t backing_above = 0, backing_oblique = 0;
    for (uint32_t y = 0; y < m.height(); ++y)
        for (uint32_t x = 0; x < m.width(); ++x) {
            backing_above += luminance(above, x, y) < 0.5 * mean(above);
            backing_oblique += luminance(oblique, x, y) < 0.5 * mean(oblique);
        }
    EXPECT_LT(backing_oblique * 4, backing_above * 3) << backing_oblique << " vs " << backing_above;
    double dot = 0, norm_above = 0, norm_oblique = 0;
    for (uint32_t x = 0; x < m.width(); ++x) {
        const double a = luminance(above, x, 0) - mean(above), b = luminance(oblique, x, 0) - mean(oblique);
        dot += a * b;
        norm_above += a * a;
        norm_oblique += b * b;
    }
    EXPECT_LT(dot / std::sqrt(norm_above * norm_oblique), 0.9);
}

// The tangent frame's y points up the image (toward row 0) and x along a row: a surface that rises
// toward the next row (down the image) tilts its normal toward +y, one that rises toward the next
// column tilts it toward -x. A frame with y down the image fails both sums' signs for y.
TEST(Synth, NormalsFollowTheFrameConvention) {
    for (const char* preset : {"bumps", "weave"}) {
        SynthOptions o;
        o.preset = preset;
        o.width = o.height = 32;
        const SynthMaterial m = SynthMaterial::create(o);
        double along_y = 0, along_x = 0;
        for (uint32_t y = 1; y + 1 < 32; ++y)
            for (uint32_t x = 1; x + 1 < 32; ++x) {
                const Vec3 n = m.surface(x, y).normal;
                const double rise_down = m.surface(x, y + 1).height - m.surface(x, y - 1).height;
                const double rise_right = m.surface(x + 1, y).height - m.surface(x - 1, y).height;
                along_y += n.y * rise_down;
                along_x += n.x * rise_right;
            }
        EXPECT_GT(along_y, 0) << preset;
        EXPECT_LT(along_x, 0) << preset;
    }
}

TEST(Synth, TheTileWraps) {
    for (const std::string& preset : synth_presets()) {
        const SynthMaterial m = material(preset, 20);  // not a multiple of any feature size
        double interior = 0, seam = 0;
        for (uint32_t y = 0; y < m.height(); ++y) {
            for (uint32_t x = 0; x + 1 < m.width(); ++x)
                interior = std::max(interior, std::abs(m.surface(x + 1, y).height - m.surface(x, y).height));
            seam = std::max(seam, std::abs(m.surface(0, y).height - m.surface(m.width() - 1, y).height));
        }
        for (uint32_t x = 0; x < m.width(); ++x) {
            for (uint32_t y = 0; y + 1 < m.height(); ++y)
                interior = std::max(interior, std::abs(m.surface(x, y + 1).height - m.surface(x, y).height));
            seam = std::max(seam, std::abs(m.surface(x, 0).height - m.surface(x, m.height() - 1).height));
        }
        EXPECT_LE(seam, interior * 1.0001 + 1e-9) << preset;
    }
}

TEST(Synth, BadOptionsAreErrorsNamingTheProblem) {
    expect_error([] { SynthMaterial::create({"velvet", 8, 8, 1}); },
                 {"unknown synthetic preset 'velvet'", "corduroy", "brushed-metal"});
    expect_error([] { SynthMaterial::create({"weave", 0, 8, 1}); }, {"0x8", "empty"});
    expect_error([] { SynthMaterial::create({"weave", 8, 100000, 1}); }, {"too large"});
    expect_error([] { synth_preset_summary("velvet"); }, {"velvet"});
    expect_error([] { synth_format_from_name("jpg"); }, {"'jpg'", "png8", "exr-half"});
    const SynthMaterial m = material("bumps", 8);
    expect_error([&] { m.evaluate(8, 0, kUp, kUp); }, {"(8, 0)", "outside"});
    expect_error([&] { m.surface(0, 9); }, {"(0, 9)", "outside"});
}

TEST(Synth, FormatsRoundTripByName) {
    for (PixelFormat f : {PixelFormat::uint8, PixelFormat::uint16, PixelFormat::half, PixelFormat::float32})
        EXPECT_EQ(synth_format_from_name(synth_format_name(f)), f);
    EXPECT_EQ(synth_file_extension(PixelFormat::uint16), ".png");
    EXPECT_EQ(synth_file_extension(PixelFormat::half), ".exr");
}

TEST(SynthWriter, WritesTheBonnLayoutThatParsesBackToTheRightAnglesAndValues) {
    test::TempDir tmp;
    const SynthMaterial m = material("bumps", 6, 3);
    const std::vector<Angles> light_angles = {{0, 0}, {37.5, 12.25}, {75, 300}};
    const std::vector<Angles> view_angles = {{15, 60}, {62.5, 181}};
    const DirectionSet lights = DirectionSet::from_angles(light_angles), views = DirectionSet::from_angles(view_angles);
    const fs::path out = tmp / "out";
    SynthWriteOptions options;
    options.format = PixelFormat::float32;
    std::size_t last = 0;
    options.progress = [&](std::size_t done, std::size_t total) {
        EXPECT_EQ(done, last + 1);
        EXPECT_EQ(total, 6u);
        last = done;
    };
    write_synth_bonn(m, lights, views, out, options);
    EXPECT_EQ(last, 6u);

    std::set<std::size_t> indices;
    for (const auto& entry : fs::recursive_directory_iterator(out)) {
        if (!entry.is_regular_file() || entry.path().filename() == "synth.json") continue;
        const fs::path relative = fs::relative(entry.path(), out);
        EXPECT_EQ(relative.extension(), ".exr");
        const auto angles = parse_bonn_path(relative);
        ASSERT_TRUE(angles) << relative;
        const std::size_t index = std::stoul(relative.filename().string().substr(0, 5));
        indices.insert(index);
        const std::size_t vi = index / lights.size(), li = index % lights.size();
        ASSERT_LT(vi, views.size());
        EXPECT_NEAR(angles->light.theta_deg, light_angles[li].theta_deg, 1e-6) << relative;
        EXPECT_NEAR(angles->light.phi_deg, light_angles[li].phi_deg, 1e-6) << relative;
        EXPECT_NEAR(angles->view.theta_deg, view_angles[vi].theta_deg, 1e-6) << relative;
        EXPECT_NEAR(angles->view.phi_deg, view_angles[vi].phi_deg, 1e-6) << relative;
        EXPECT_EQ(read_image_rgb(entry.path()).pixels, m.render(lights[li], views[vi]).pixels) << relative;
    }
    EXPECT_EQ(indices.size(), 6u);

    std::ifstream json_file(out / "synth.json");
    const nlohmann::json info = nlohmann::json::parse(json_file);
    EXPECT_EQ(info["preset"], "bumps");
    EXPECT_EQ(info["seed"], 3);
    EXPECT_EQ(info["width"], 6);
    EXPECT_EQ(info["format"], "exr");
    EXPECT_EQ(info["lights"].size(), 3u);
    EXPECT_NEAR(info["views"][1]["theta_deg"].get<double>(), 62.5, 1e-9);

    // The project's reader takes it as a dataset.
    const Dataset dataset = Dataset::open(out);
    EXPECT_EQ(dataset.sample_count(), 6u);
    EXPECT_EQ(dataset.width(), 6u);
    EXPECT_TRUE(dataset.is_grid());
    // Nothing but the dataset beside it: the temporary folder was renamed into place.
    EXPECT_EQ(std::distance(fs::directory_iterator(tmp.path()), fs::directory_iterator()), 1);
}

TEST(SynthWriter, RefusesANonEmptyFolderUnlessToldAndLeavesNothingOnCancel) {
    test::TempDir tmp;
    const SynthMaterial m = material("corduroy", 4);
    const DirectionSet lights = DirectionSet::from_angles(std::vector<Angles>{{0, 0}, {45, 90}});
    const fs::path out = tmp / "out";
    fs::create_directory(out);
    write_synth_bonn(m, lights, lights, out);  // an empty folder is fine
    EXPECT_EQ(count_files(out, ".png"), 4u);

    expect_error([&] { write_synth_bonn(m, lights, lights, out); }, {out.string(), "not empty"});
    SynthWriteOptions replace;
    replace.overwrite = true;
    replace.format = PixelFormat::uint16;
    write_synth_bonn(m, lights, lights, out, replace);
    EXPECT_EQ(count_files(out, ".png"), 4u);

    const fs::path cancelled_out = tmp / "cancelled";
    SynthWriteOptions cancel;
    std::size_t polls = 0;
    cancel.cancelled = [&] { return ++polls > 2; };
    EXPECT_THROW(write_synth_bonn(m, lights, lights, cancelled_out, cancel), Cancelled);
    EXPECT_FALSE(fs::exists(cancelled_out));
    EXPECT_EQ(std::distance(fs::directory_iterator(tmp.path()), fs::directory_iterator()), 1)
        << "the temporary folder was left behind";
}

// ---- The command ----

std::string synth_command() { return (test::cli_dir() / "btf-synth").string(); }

TEST(SynthCli, WritesAllBonnPairsOfATinyMaterial) {
    test::TempDir tmp;
    const auto r = test::run_command(synth_command() + " --preset weave --size 8x8 --seed 5 -o " + (tmp / "out").string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(count_files(tmp / "out", ".png"), 6561u);
    EXPECT_TRUE(fs::exists(tmp / "out" / "synth.json"));
    EXPECT_NE(r.output.find("wrote 6561 images"), std::string::npos) << r.output;
    // Same seed, same pixels: the command renders what the library renders.
    const Image first = read_image_rgb(tmp / "out" / bonn_image_path(0, {{0, 0}, {0, 0}}, ".png"));
    const Image truth = material("weave", 8, 5).render(kUp, kUp);
    for (std::size_t i = 0; i < truth.pixels.size(); ++i)
        EXPECT_NEAR(first.pixels[i], std::clamp(truth.pixels[i], 0.0f, 1.0f), 0.5 / 255 + 1e-6);

    const auto again = test::run_command(synth_command() + " --size 8 -o " + (tmp / "out").string());
    EXPECT_EQ(again.exit_code, 1) << again.output;
    EXPECT_NE(again.output.find("not empty"), std::string::npos) << again.output;
}

TEST(SynthCli, ReadsDirectionFilesInBothForms) {
    test::TempDir tmp;
    test::write_file(tmp / "lights.txt", "# theta phi (degrees)\n0 0\n30 90\n\n75 330.5  # grazing\n");
    test::write_file(tmp / "views.txt", "0 0 1\n0.5 0 0.8660254037844386\n");
    const auto r = test::run_command(synth_command() + " --size 5x3 --format exr-half --lights " +
                                     (tmp / "lights.txt").string() + " --views " + (tmp / "views.txt").string() +
                                     " --force -o " + (tmp / "out").string());
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_EQ(count_files(tmp / "out", ".exr"), 6u);
    const Image image = read_image_rgb(tmp / "out" / bonn_image_path(5, {{75, 330.5}, {30, 0}}, ".exr"));
    EXPECT_EQ(image.width, 5u);
    EXPECT_EQ(image.height, 3u);
}

TEST(SynthCli, RejectsBadInputSayingWhy) {
    test::TempDir tmp;
    const std::string out = " -o " + (tmp / "out").string();
    struct Case {
        std::string arguments;
        int exit_code;
        std::string message;
    };
    test::write_file(tmp / "long.txt", "0 0 1\n0 0 2\n");
    test::write_file(tmp / "mixed.txt", "0 0\n0 0 1\n");
    test::write_file(tmp / "repeat.txt", "10 20\n30 40\n10 20\n");
    test::write_file(tmp / "word.txt", "10 north\n");
    const std::vector<Case> cases = {
        {"--preset velvet" + out, 1, "unknown synthetic preset 'velvet'"},
        {"--size 0x8" + out, 1, "empty"},
        {"--size 8y8" + out, 2, "--size '8y8'"},
        {"--seed -3" + out, 2, "--seed '-3'"},
        {"--format tiff" + out, 1, "unknown image format 'tiff'"},
        {"--size 4", 2, "no output folder"},
        {"--lights " + (tmp / "none.txt").string() + out, 1, "cannot open"},
        {"--lights " + (tmp / "long.txt").string() + out, 1, "long.txt:2: direction (0, 0, 2) is not unit length"},
        {"--views " + (tmp / "mixed.txt").string() + out, 1, "mixed.txt:2: mixes"},
        {"--views " + (tmp / "repeat.txt").string() + out, 1, "repeat.txt:3: repeats the view direction on line 1"},
        {"--lights " + (tmp / "word.txt").string() + out, 1, "word.txt:1: 'north' is not a number"},
    };
    for (const Case& c : cases) {
        const auto r = test::run_command(synth_command() + " " + c.arguments);
        EXPECT_EQ(r.exit_code, c.exit_code) << c.arguments << "\n" << r.output;
        EXPECT_NE(r.output.find(c.message), std::string::npos) << c.arguments << "\n" << r.output;
    }
    EXPECT_FALSE(fs::exists(tmp / "out"));
}

TEST(SynthCli, ListsPresetsAndExplainsOptions) {
    const auto list = test::run_command(synth_command() + " --list-presets");
    EXPECT_EQ(list.exit_code, 0);
    for (const std::string& name : synth_presets()) EXPECT_NE(list.output.find(name), std::string::npos);
    const auto help = test::run_command(synth_command() + " --help");
    EXPECT_EQ(help.exit_code, 0);
    for (const char* option : {"--preset", "--size", "--seed", "--format", "--lights", "--views", "--force", "-o"})
        EXPECT_NE(help.output.find(option), std::string::npos) << option;
    EXPECT_NE(help.output.find("32x32"), std::string::npos);
}

}  // namespace
}  // namespace btf
