// Appearance-space synthesis over a model (compute/texture/texture_synthesis.h) and its index map's
// file (texture_map.h): deterministic for a seed, neighbourhoods as good as the exemplar's own, no
// seams from a periodic exemplar, no verbatim copies of it, bad inputs refused, btf-texture.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>
#include <random>

#include <OpenImageIO/imageio.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "data/dataset.h"
#include "data/level_store.h"
#include "image/image.h"
#include "model/model_file.h"
#include "model/model_filter.h"
#include "model/srbf_model.h"
#include "test_support.h"
#include "texture_map/texture_map.h"
#include "texture/texture_synthesis.h"
#include "kernels/texture_correction.h"
#include "vk/vulkan.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

const ModelShape kShape{2, 1, Reparam::halfway};

// A tileable material of `size` texels: bricks (period 16 x 8, every other row shifted) whose
// colour varies per brick, mortar between them, and a second lobe whose width follows a diagonal
// grain; periodic over `size` when size is a multiple of 16.
ModelFile brick_model(uint32_t size, const std::string& key = "brick-key") {
    ModelFile m;
    m.shape = kShape;
    m.source_name = "bricks";
    m.source_key = key;
    ModelLevel level;
    level.width = level.height = size;
    std::vector<double> params;
    for (uint32_t y = 0; y < size; ++y)
        for (uint32_t x = 0; x < size; ++x) {
            std::vector<double> p = default_params(kShape);
            const uint32_t row = y / 8, shifted = (x + (row % 2) * 8) % size;
            const bool mortar = y % 8 == 0 || shifted % 16 == 0;
            const uint32_t brick = (row * 7 + shifted / 16 * 3) % 5;
            for (uint32_t c = 0; c < 3; ++c)
                p[kShape.lobe_offset(0) + c] = mortar ? 0.6 : 0.15 + 0.08 * double((brick + c) % 5);
            for (uint32_t c = 0; c < 3; ++c) p[kShape.lobe_offset(1) + c] = 0.05 + 0.04 * double((x + y) % 4);
            params.insert(params.end(), p.begin(), p.end());
        }
    level.planes = params_to_planes(kShape, params, std::size_t{size} * size);
    m.levels.push_back(std::move(level));
    return m;
}

double percentile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, static_cast<std::size_t>(q * double(v.size())))];
}

TEST(TextureSynthesis, TheFeaturesAreTheModelAtTheFeaturePairs) {
    const ModelFile model = brick_model(32);
    const Exemplar e = exemplar_from_model(model, true, 2);
    ASSERT_EQ(e.feature_dims, kFeaturePairs * 3);
    const auto pairs = feature_pairs();
    for (auto [x, y] : {std::pair{3u, 4u}, std::pair{17u, 0u}, std::pair{31u, 31u}}) {
        const PlaneModel texel(model.shape, texel_planes(model, 0, x, y));
        for (std::size_t p = 0; p < pairs.size(); ++p)
            for (int c = 0; c < 3; ++c)
                EXPECT_NEAR(e.features[(std::size_t{y} * 32 + x) * e.feature_dims + p * 3 + std::size_t(c)],
                            std::max(0.0, texel(pairs[p].first, pairs[p].second)[c]), 1e-6);
    }
    EXPECT_EQ(e.levels, 6u);  // spacing 32 down to 1
    EXPECT_EQ(e.spacing(0), 32u);
    EXPECT_EQ(e.spacing(5), 1u);
}

TEST(TextureSynthesis, WithoutJitterOrCorrectionItTilesTheExemplar) {
    const Exemplar e = exemplar_from_model(brick_model(32), true, 2);
    SynthesisOptions o;
    o.width = 80, o.height = 48, o.jitter = 0, o.passes = 0;
    const TextureMap map = synthesize(e, o);
    for (uint32_t y = 0; y < map.height; ++y)
        for (uint32_t x = 0; x < map.width; ++x) {
            ASSERT_EQ(map.x(x, y), x % 32) << x << " " << y;
            ASSERT_EQ(map.y(x, y), y % 32) << x << " " << y;
        }
}

TEST(TextureSynthesis, JitterOnlyAtCoarseLevelsKeepsTheFineLevelsCoherent) {
    // Jitter at spacings 32 and 16 only, no correction: within every aligned 16 x 16 block of the
    // output the exemplar continues as it is (its fine structure intact), while the blocks move.
    const Exemplar e = exemplar_from_model(brick_model(32), true, 2);
    SynthesisOptions o;
    o.width = o.height = 64, o.jitter = 1, o.passes = 0, o.jitter_min_spacing = 16, o.seed = 3;
    const TextureMap map = synthesize(e, o);
    std::size_t across_blocks = 0, moved = 0;
    for (uint32_t y = 0; y < map.height; ++y)
        for (uint32_t x = 0; x + 1 < map.width; ++x) {
            const bool coherent = map.x(x + 1, y) == (map.x(x, y) + 1) % 32 && map.y(x + 1, y) == map.y(x, y);
            if ((x + 1) % 16 != 0) {
                ASSERT_TRUE(coherent) << x << "," << y;
            } else {
                ++across_blocks;
                moved += !coherent;
            }
        }
    EXPECT_GT(moved, across_blocks / 2) << "the coarse levels' jitter should move the blocks";
    o.jitter_min_spacing = 1;
    EXPECT_NE(synthesize(e, o).coords, map.coords);
}

TEST(TextureSynthesis, TheSameSeedGivesTheSameMapWhateverTheThreads) {
    const Exemplar e = exemplar_from_model(brick_model(32), true, 2);
    SynthesisOptions o;
    o.width = o.height = 64, o.seed = 7, o.threads = 1;
    const TextureMap one = synthesize(e, o);
    o.threads = 2;
    EXPECT_EQ(synthesize(e, o).coords, one.coords);
    o.seed = 8;
    EXPECT_NE(synthesize(e, o).coords, one.coords);
}

// The quality measures of a 96 x 96 synthesis from a periodic 32 x 32 exemplar (made once).
struct Quality {
    std::vector<double> distances, self;
    TextureMap map;
};
const Exemplar& bricks_exemplar() {
    static const Exemplar e = exemplar_from_model(brick_model(32), true, 2);
    return e;
}
Quality synthesize_bricks(uint64_t seed, double jitter = SynthesisOptions{}.jitter) {
    const Exemplar& e = bricks_exemplar();
    SynthesisOptions o;
    o.width = o.height = 96, o.seed = seed, o.jitter = jitter;
    Quality q;
    q.map = synthesize(e, o);
    q.distances = neighbourhood_distances(e, q.map);
    static const std::vector<double> self = exemplar_self_distances(e);
    q.self = self;
    return q;
}

TEST(TextureSynthesis, OutputNeighbourhoodsAreAsCloseToTheExemplarAsItsOwnAreToEachOther) {
    for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
        const Quality q = synthesize_bricks(seed);
        const double self_max = *std::max_element(q.self.begin(), q.self.end());
        const double p50 = percentile(q.distances, 0.5), p90 = percentile(q.distances, 0.9), p99 = percentile(q.distances, 0.99);
        std::printf("seed %llu: output neighbourhood distance median %.4g p90 %.4g p99 %.4g max %.4g; exemplar's nearest other: "
                    "median %.4g max %.4g\n",
                    static_cast<unsigned long long>(seed), p50, p90, p99, *std::max_element(q.distances.begin(), q.distances.end()),
                    percentile(q.self, 0.5), self_max);
        // The bound measured on the exemplar: its most isolated neighbourhood's distance to the
        // nearest other. 90% of the output's neighbourhoods are within it (the rest: the seams
        // between patches), half within its median.
        EXPECT_LE(p90, self_max) << "seed " << seed;
        EXPECT_LE(p50, percentile(q.self, 0.5)) << "seed " << seed;
    }
}

// Where the output copies the exemplar across its edge (horizontal neighbours whose coordinates
// continue from column 31 to column 0, and likewise rows), its neighbourhoods are as good as where
// it copies the exemplar across its middle (column 15 to 16, row 15 to 16), where the bricks (16
// columns and 8 rows apart) look the same: the appearance space wraps with the exemplar.
// Pooled over 16 seeds: each map's few seams between patches make one map's means noisy (over the
// first five alone the edge's mean was 1.25 x the middle's, over 20 1.04 x).
TEST(TextureSynthesis, APeriodicExemplarLeavesNoSeamWhereItWraps) {
    double across = 0, middle = 0;
    std::size_t n_across = 0, n_middle = 0;
    for (uint64_t seed = 1; seed <= 16; ++seed) {
        const Quality q = synthesize_bricks(seed);
        const TextureMap& m = q.map;
        for (uint32_t y = 0; y + 1 < m.height; ++y)
            for (uint32_t x = 0; x + 1 < m.width; ++x)
                for (const auto& [dx, dy] : {std::pair{1u, 0u}, std::pair{0u, 1u}}) {
                    const uint32_t ax = m.x(x, y), ay = m.y(x, y), bx = m.x(x + dx, y + dy), by = m.y(x + dx, y + dy);
                    if (bx != (ax + dx) % 32 || by != (ay + dy) % 32) continue;  // not a copy of the exemplar here
                    const double d = q.distances[std::size_t{y} * m.width + x] + q.distances[std::size_t{y + dy} * m.width + x + dx];
                    const uint32_t from = dx == 1 ? ax : ay;
                    if (from == 31) across += d, ++n_across;
                    if (from == 15) middle += d, ++n_middle;
                }
    }
    ASSERT_GT(n_across, 1000u) << "the maps copy the exemplar across its edge";
    ASSERT_GT(n_middle, 1000u);
    const double across_mean = across / double(n_across), middle_mean = middle / double(n_middle);
    std::printf("coherent neighbours across the exemplar's edge: mean distance %.4g (%zu pairs), across its middle %.4g (%zu)\n",
                across_mean, n_across, middle_mean, n_middle);
    EXPECT_LE(across_mean, 1.2 * middle_mean);
}

TEST(TextureSynthesis, NoVerbatimCopyOfTheExemplarLargerThanAPatch) {
    // The stated bound on a run of texels copied in order along a row, with the jitter at its most
    // (--jitter 1): less than the exemplar's width, no row of it copied whole (measured: 18 to 26).
    // The default (0.5) favours the neighbourhoods' match over variety: its runs reach two exemplar
    // widths on these bricks.
    constexpr uint32_t kPatch = 31;
    for (uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
        Quality q = synthesize_bricks(seed, 1.0);
        const TextureMap& m = q.map;
        // Offsets between horizontal neighbours' coordinates: (1, 0) is a verbatim copy.
        std::size_t coherent = 0, pairs = 0;
        uint32_t longest = 0;
        for (uint32_t y = 0; y < m.height; ++y) {
            uint32_t run = 1;
            for (uint32_t x = 0; x + 1 < m.width; ++x, ++pairs) {
                const bool same = m.x(x + 1, y) == (m.x(x, y) + 1) % 32 && m.y(x + 1, y) == m.y(x, y);
                coherent += same;
                run = same ? run + 1 : 1;
                longest = std::max(longest, run);
            }
        }
        const double fraction = double(coherent) / double(pairs);
        std::printf("seed %llu: %.1f%% of horizontal neighbours coherent, longest coherent run %u texels\n",
                    static_cast<unsigned long long>(seed), 100 * fraction, longest);
        EXPECT_LE(longest, kPatch);
        EXPECT_LT(fraction, 0.95) << "the output is the exemplar repeated";
    }
}

TEST(TextureSynthesis, ANonPeriodicExemplarKeepsNeighbourhoodsInside) {
    const Exemplar e = exemplar_from_model(brick_model(40), false, 2);
    SynthesisOptions o;
    o.width = o.height = 64;
    const TextureMap map = synthesize(e, o);
    for (uint32_t y = 0; y < map.height; ++y)
        for (uint32_t x = 0; x < map.width; ++x) {
            ASSERT_GE(map.x(x, y), 1u);
            ASSERT_LE(map.x(x, y), 38u);
            ASSERT_GE(map.y(x, y), 1u);
            ASSERT_LE(map.y(x, y), 38u);
        }
}

TEST(TextureSynthesis, BadInputsAreRefusedByName) {
    const Exemplar e = exemplar_from_model(brick_model(16), true, 2);
    SynthesisOptions o;
    o.width = 0;
    EXPECT_THAT(test::error_of([&] { synthesize(e, o); }), HasSubstr("1 to 16384 texels per side, got 0x512"));
    o.width = 32, o.jitter = 1.5;
    EXPECT_THAT(test::error_of([&] { synthesize(e, o); }), HasSubstr("jitter must be in [0, 1], got 1.5"));
    EXPECT_THAT(test::error_of([&] { exemplar_from_features(0, 4, 3, {}, true); }), HasSubstr("the exemplar is empty"));
    ModelFile empty;
    empty.shape = kShape;
    EXPECT_THAT(test::error_of([&] { exemplar_from_model(empty, true); }), HasSubstr("no texels"));
    std::vector<float> nan(4 * 4 * 3, 0.5f);
    nan[7] = std::nanf("");
    EXPECT_THAT(test::error_of([&] { exemplar_from_features(4, 4, 3, nan, true); }), HasSubstr("not finite"));
}

// From a dataset: the exemplar's features are its level store's values at samples spread evenly, and
// btf-texture makes a map of it (with no source key: models of other store options have others).
TEST(TextureSynthesis, ADatasetsExemplarIsItsMeasuredValues) {
    test::TempDir dir;
    const std::vector<Angles> lights = {{0, 0}, {30, 0}, {30, 120}, {45, 240}, {60, 60}};
    const std::vector<Angles> views = {{0, 0}, {30, 180}, {60, 90}};
    test::write_bonn_dataset(dir / "stripes", lights, views, 16, 16, PixelFormat::half, [](uint32_t x, uint32_t y, uint32_t c, std::size_t s) {
        return 0.1f + 0.05f * float((x / 4 + y / 4) % 3) + 0.02f * float(c) + 0.01f * float(s);
    });
    const Dataset dataset = Dataset::open(dir / "stripes");
    StoreOptions options;
    options.precision = Precision::fp32;
    const LevelStore store = LevelStore::build(dataset, dir / "store", options);
    const Exemplar e = exemplar_from_store(store, true, 2);
    ASSERT_EQ(e.feature_dims, 15u * 3);  // all 15 samples (fewer than 48)
    std::vector<float> texel(store.values_per_texel());
    store.read_texel(0, 5, 9, texel);
    for (std::size_t i = 0; i < 45; ++i) EXPECT_EQ(e.features[(9 * 16 + 5) * 45 + i], texel[i]) << i;

    const auto run = test::run_command("'" + (test::cli_dir() / "btf-texture").string() + "' '" + (dir / "stripes").string() +
                                       "' --size 64 --cache '" + (dir / "cache").string() + "' -o '" + (dir / "map.exr").string() + "'");
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_THAT(run.output, HasSubstr("dataset"));
    const TextureMapFile map = read_texture_map(dir / "map.exr");
    EXPECT_EQ(map.map.width, 64u);
    EXPECT_EQ(map.map.exemplar_width, 16u);
    EXPECT_EQ(map.source_name, "stripes");
    EXPECT_EQ(map.source_key, "");
}

// The correction kernel (shaders/texture_correction.comp) against its CPU twin: the same coordinates
// bit for bit, on random levels (periodic or not, spacings 1 to 8, odd and tiny grids) and through
// whole syntheses.
class TextureCorrection : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        vk::ContextOptions o;
        o.validation = true;
        ctx_ = new vk::Context(o);
    }
    static void TearDownTestSuite() { delete ctx_; }
    void TearDown() override {
        EXPECT_EQ(ctx_->validation_error_count(), 0u) << ::testing::PrintToString(ctx_->validation_messages());
        ctx_->clear_validation_messages();
    }
    static vk::Context* ctx_;
};
vk::Context* TextureCorrection::ctx_ = nullptr;

TEST_F(TextureCorrection, TheKernelEqualsItsCpuTwinOnRandomLevels) {
    std::mt19937 rng(11);
    TextureCorrectionKernel kernel(*ctx_);
    struct Case {
        uint32_t ew, eh;
        bool periodic;
        uint32_t spacing, gw, gh, passes;
    };
    std::size_t changed = 0;
    for (const Case c : {Case{16, 16, true, 1, 37, 23, 2}, Case{24, 12, false, 2, 20, 31, 3}, Case{9, 13, true, 8, 7, 5, 1},
                         Case{32, 32, false, 4, 1, 1, 2}, Case{20, 20, true, 1, 2, 65, 4}}) {
        const std::size_t texels = std::size_t{c.ew} * c.eh;
        std::vector<float> values(texels * kCorrectionDims);
        std::normal_distribution<float> normal;
        for (float& v : values) v = normal(rng);
        const std::vector<int32_t> appearance = quantize_appearance(values);
        std::vector<uint32_t> similar(texels * kCorrectionCoherence);
        for (uint32_t& v : similar) v = uint32_t(rng() % texels);
        const CorrectionLevel level{c.ew, c.eh, c.periodic, c.spacing, appearance, similar};
        CoordinateGrid grid{c.gw, c.gh, {}};
        for (std::size_t i = 0; i < std::size_t{c.gw} * c.gh; ++i) {
            int64_t x = rng() % c.ew, y = rng() % c.eh;
            keep_inside(level, x, y);
            grid.coords.insert(grid.coords.end(), {int32_t(x), int32_t(y)});
        }
        CoordinateGrid on_cpu = grid, on_device = grid;
        correct_on_cpu(level, on_cpu, c.passes, 2);
        kernel.run(level, on_device, c.passes);
        EXPECT_EQ(on_device.coords, on_cpu.coords) << c.ew << "x" << c.eh << (c.periodic ? " periodic" : "") << " spacing "
                                                   << c.spacing << " grid " << c.gw << "x" << c.gh;
        // A sub-pass split over several submissions (as a large level is) corrects the same.
        CoordinateGrid in_parts = grid;
        kernel.run(level, in_parts, c.passes, 13);
        EXPECT_EQ(in_parts.coords, on_cpu.coords) << "in submissions of 13 texels, grid " << c.gw << "x" << c.gh;
        for (std::size_t i = 0; i < grid.coords.size(); ++i) changed += grid.coords[i] != on_cpu.coords[i];
        for (std::size_t i = 0; i < on_cpu.coords.size(); i += 2) {
            int64_t x = on_cpu.coords[i], y = on_cpu.coords[i + 1];
            keep_inside(level, x, y);
            ASSERT_EQ(x, on_cpu.coords[i]) << "the corrected coordinates stay inside";
            ASSERT_EQ(y, on_cpu.coords[i + 1]);
        }
    }
    EXPECT_GT(changed, 100u) << "the passes should move coordinates (else equality says little)";
}

TEST_F(TextureCorrection, SynthesesOnTheDeviceAndOnTheCpuGiveTheSameMap) {
    for (const bool periodic : {true, false}) {
        const Exemplar e = exemplar_from_model(brick_model(periodic ? 32 : 40), periodic, 2);
        SynthesisOptions o;
        o.width = 80, o.height = 56, o.seed = 4;
        const TextureMap on_cpu = synthesize(e, o);
        o.device = ctx_;
        const TextureMap on_device = synthesize(e, o);
        EXPECT_EQ(on_device.coords, on_cpu.coords) << (periodic ? "periodic" : "not periodic");
    }
}

TEST_F(TextureCorrection, BadLevelsAreRefusedByName) {
    const std::vector<int32_t> appearance(16 * kCorrectionDims, 0);
    const std::vector<uint32_t> similar(16 * kCorrectionCoherence, 0);
    CoordinateGrid grid{2, 2, {0, 0, 1, 1, 2, 2, 3, 3}};
    TextureCorrectionKernel kernel(*ctx_);
    std::vector<int32_t> loud = appearance;
    loud[5] = kAppearanceLimit + 1;
    EXPECT_THAT(test::error_of([&] { correct_on_cpu({4, 4, true, 1, loud, similar}, grid, 1); }), HasSubstr("over the limit"));
    EXPECT_THAT(test::error_of([&] { kernel.run({4, 4, true, 1, loud, similar}, grid, 1); }), HasSubstr("over the limit"));
    std::vector<uint32_t> far = similar;
    far[3] = 16;
    EXPECT_THAT(test::error_of([&] { correct_on_cpu({4, 4, true, 1, appearance, far}, grid, 1); }),
                HasSubstr("similar texel 16 outside the exemplar"));
    CoordinateGrid outside = grid;
    outside.coords[7] = 4;
    EXPECT_THAT(test::error_of([&] { kernel.run({4, 4, true, 1, appearance, similar}, outside, 1); }),
                HasSubstr("coordinate (3, 4) of texel 3 outside the exemplar"));
    EXPECT_THAT(test::error_of([&] { correct_on_cpu({4, 4, true, 1, std::span(appearance).first(8), similar}, grid, 1); }),
                HasSubstr("8 appearance values for 16 texels"));
    EXPECT_EQ(quantize_appearance(std::vector<float>{0, 0}), (std::vector<int32_t>{0, 0}));
    EXPECT_EQ(quantize_appearance(std::vector<float>{-2, 1, 0.5f}), (std::vector<int32_t>{-kAppearanceLimit, 1024, 512}));
}

TEST(TextureMapFile, RoundTripsAndRefusesAMapOfAnotherModel) {
    test::TempDir dir;
    const ModelFile model = brick_model(16);
    const Exemplar e = exemplar_from_model(model, true, 2);
    SynthesisOptions o;
    o.width = 40, o.height = 24, o.seed = 3;
    const TextureMap map = synthesize(e, o);
    const fs::path file = dir / "map.exr";
    write_texture_map(file, {map, model.source_name, model.source_key, 3, 0.5, true, 4});
    const TextureMapFile back = read_texture_map(file);
    EXPECT_EQ(back.jitter_min_spacing, 4u);
    EXPECT_EQ(back.map.coords, map.coords);
    EXPECT_EQ(back.map.exemplar_width, 16u);
    EXPECT_EQ(back.seed, 3u);
    EXPECT_EQ(back.source_key, "brick-key");
    EXPECT_NO_THROW(check_map_fits_model(back, model, "map.exr"));
    // Any EXR reader sees two uint channels.
    auto in = OIIO::ImageInput::open(file.string());
    ASSERT_TRUE(in);
    EXPECT_EQ(in->spec().nchannels, 2);
    EXPECT_EQ(in->spec().format, OIIO::TypeDesc::UINT);
    in->close();

    EXPECT_THAT(test::error_of([&] { check_map_fits_model(back, brick_model(32), "map.exr"); }),
                HasSubstr("map.exr: a map of a 16x16 model (bricks), not of this 32x32 one"));
    EXPECT_THAT(test::error_of([&] { check_map_fits_model(back, brick_model(16, "other-key"), "map.exr"); }),
                HasSubstr("a map of a model of another dataset"));
    // Not a map, and a map naming texels outside its exemplar.
    write_image(dir / "image.exr", Image(4, 4, 3, 0.5f), PixelFormat::half);
    EXPECT_THAT(test::error_of([&] { read_texture_map(dir / "image.exr"); }), HasSubstr("not a texture map"));
    TextureMap bad = map;
    bad.coords[10] = 16;
    write_texture_map(dir / "bad.exr", {bad, "bricks", "brick-key", 3, 0.5, true});
    EXPECT_THAT(test::error_of([&] { read_texture_map(dir / "bad.exr"); }), HasSubstr("names exemplar texel (16,"));
    // From the file's bytes in memory (an upload): the same map, the same checks, named as the caller says.
    const auto bytes_of = [](const fs::path& f) {
        std::ifstream stream(f, std::ios::binary);
        const std::string text{std::istreambuf_iterator<char>(stream), std::istreambuf_iterator<char>()};
        std::vector<std::byte> bytes(text.size());
        std::memcpy(bytes.data(), text.data(), text.size());
        return bytes;
    };
    const TextureMapFile uploaded = read_texture_map(bytes_of(file), "the upload");
    EXPECT_EQ(uploaded.map.coords, map.coords);
    EXPECT_EQ(uploaded.source_key, "brick-key");
    EXPECT_EQ(uploaded.jitter_min_spacing, 4u);
    EXPECT_THAT(test::error_of([&] { read_texture_map(bytes_of(dir / "bad.exr"), "the upload"); }),
                HasSubstr("the upload: texel ("));
    EXPECT_THAT(test::error_of([&] { read_texture_map(bytes_of(dir / "image.exr"), "the upload"); }), HasSubstr("the upload: not a texture map"));
    EXPECT_THAT(test::error_of([&] { read_texture_map(std::vector<std::byte>(7, std::byte{1}), "the upload"); }),
                HasSubstr("the upload: not a readable OpenEXR file"));
    EXPECT_THAT(test::error_of([&] { read_texture_map(std::vector<std::byte>(), "the upload"); }), HasSubstr("the upload: empty"));
}

TEST(TextureMapLookup, CarriesThePositionWithinATexelToTheExemplarAndRepeats) {
    // A 3x2 map over a 4x4 exemplar.
    const TextureMap map{3, 2, 4, 4, {3, 0, 1, 2, 0, 3, 2, 2, 0, 0, 3, 3}};
    auto expect_at = [&](double u, double v, double eu, double ev) {
        const ExemplarCoordinates e = map_lookup(map, u, v);
        EXPECT_NEAR(e.u, eu, 1e-12) << u << "," << v;
        EXPECT_NEAR(e.v, ev, 1e-12) << u << "," << v;
    };
    // Map texel (1, 0) names exemplar texel (1, 2); a quarter across it and half down.
    const double u = (1 + 0.25) / 3, v = (0 + 0.5) / 2;
    expect_at(u, v, (1 + 0.25) / 4, (2 + 0.5) / 4);
    expect_at(u + 1, v - 3, (1 + 0.25) / 4, (2 + 0.5) / 4);  // the map repeats
    expect_at((2 + 0.75) / 3, (1 + 0.125) / 2, (3 + 0.75) / 4, (3 + 0.125) / 4);  // texel (2, 1) names (3, 3)
    expect_at(0, 0, 3.0 / 4, 0);
    // Just below 1 stays in the last texel, at its far edge.
    const ExemplarCoordinates edge = map_lookup(map, std::nextafter(1.0, 0.0), std::nextafter(1.0, 0.0));
    EXPECT_NEAR(edge.u, 4.0 / 4, 1e-12);
    EXPECT_NEAR(edge.v, 4.0 / 4, 1e-12);
    EXPECT_LT(edge.u, 1.0);
    EXPECT_THAT(test::error_of([&] { map_lookup(map, std::nan(""), 0); }), HasSubstr("non-finite"));
    EXPECT_THAT(test::error_of([&] { map_lookup(TextureMap{}, 0.5, 0.5); }), HasSubstr("an empty texture map"));
}

TEST(BtfTexture, WritesTheMapAndItsPreviewAndRefusesBadSizes) {
    test::TempDir dir;
    write_model(dir / "bricks.btfm", brick_model(32));
    const std::string tool = "'" + (test::cli_dir() / "btf-texture").string() + "' ";
    const auto run = test::run_command(tool + "'" + (dir / "bricks.btfm").string() + "' --size 128x64 --seed 9 -o '" +
                                       (dir / "map.exr").string() + "'");
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_THAT(run.output, HasSubstr("128x64 texels, seed 9"));
    const TextureMapFile map = read_texture_map(dir / "map.exr");
    EXPECT_EQ(map.map.width, 128u);
    EXPECT_EQ(map.map.height, 64u);
    const Image preview = read_image_rgb(dir / "map.exr.preview.png");
    EXPECT_EQ(preview.width, 128u);
    // Again, with the correction passes in the kernel: the same map.
    const auto again = test::run_command(tool + "'" + (dir / "bricks.btfm").string() + "' --size 128x64 --seed 9 -o '" +
                                         (dir / "again.exr").string() + "' --correction vulkan");
    ASSERT_EQ(again.exit_code, 0) << again.output;
    EXPECT_THAT(again.output, HasSubstr("device "));
    EXPECT_EQ(read_texture_map(dir / "again.exr").map.coords, map.map.coords);
    for (const auto& [options, why] : {std::pair{" --correction gpu", "--correction must be 'cpu' or 'vulkan', got 'gpu'"},
                                       std::pair{" --device 0", "--device needs --correction vulkan"}}) {
        const auto refused = test::run_command(tool + "'" + (dir / "bricks.btfm").string() + "' -o '" + (dir / "y.exr").string() + "'" + options);
        EXPECT_EQ(refused.exit_code, 2) << options;
        EXPECT_THAT(refused.output, HasSubstr(why));
        EXPECT_FALSE(fs::exists(dir / "y.exr"));
    }
    const auto bad = test::run_command(tool + "'" + (dir / "bricks.btfm").string() + "' --size 0x64 -o '" + (dir / "x.exr").string() + "'");
    EXPECT_EQ(bad.exit_code, 2);
    EXPECT_THAT(bad.output, HasSubstr("--size must be WxH or N with 1 to 16384 texels per side, got \"0x64\""));
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
}

}  // namespace
}  // namespace btf
