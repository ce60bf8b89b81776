// The level store: round trip against the pyramid of every input image, tile layout, reuse by
// content key, and that failures and cancels leave nothing behind.
#include <cstring>
#include <sys/wait.h>
#include <unistd.h>

#include <Imath/half.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "data/level_store.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using test::TempDir;

const std::vector<Angles> kLights = {{0, 0}, {30, 0}, {30, 120}};
const std::vector<Angles> kViews = {{0, 0}, {45, 90}};
constexpr uint32_t kWidth = 37, kHeight = 21;  // odd sizes: partial edge tiles, 6 levels

Dataset make_dataset(const TempDir& dir) {
    test::write_bonn_dataset(dir / "data", kLights, kViews, kWidth, kHeight, PixelFormat::float32, test::test_pattern);
    return Dataset::open(dir / "data");
}

std::size_t entries(const fs::path& dir) {
    return fs::exists(dir) ? std::size_t(std::distance(fs::directory_iterator(dir), fs::directory_iterator())) : 0;
}

class LevelStoreRoundTrip : public ::testing::TestWithParam<Precision> {};

TEST_P(LevelStoreRoundTrip, EverySampleOfEveryLevelMatchesItsPyramid) {
    TempDir dir;
    const Dataset dataset = make_dataset(dir);
    StoreOptions options;
    options.precision = GetParam();
    options.tile_size = 8;
    const LevelStore store = LevelStore::build(dataset, dir / "store", options);
    ASSERT_EQ(store.sample_count(), 6u);
    ASSERT_EQ(store.level_count(), pyramid_level_sizes(kWidth, kHeight).size());
    EXPECT_EQ(store.precision(), GetParam());
    for (std::size_t s = 0; s < dataset.sample_count(); ++s) {
        EXPECT_EQ(store.sample_lights()[s], dataset.light_of(s));
        EXPECT_EQ(store.sample_views()[s], dataset.view_of(s));
        const auto pyramid = build_pyramid(dataset.read_image(s));
        for (std::size_t l = 0; l < pyramid.size(); ++l) {
            const Image stored = store.sample_image(l, s);
            ASSERT_EQ(stored.width, pyramid[l].width);
            ASSERT_EQ(stored.height, pyramid[l].height);
            for (std::size_t i = 0; i < stored.pixels.size(); ++i) {
                const float expected = GetParam() == Precision::fp16 ? float(Imath::half(pyramid[l].pixels[i]))
                                                                     : pyramid[l].pixels[i];
                ASSERT_EQ(stored.pixels[i], expected) << "sample " << s << " level " << l << " value " << i;
            }
        }
    }
}

INSTANTIATE_TEST_SUITE_P(Precisions, LevelStoreRoundTrip, ::testing::Values(Precision::fp16, Precision::fp32),
                         [](const auto& param_info) { return std::string(precision_name(param_info.param)); });

TEST(LevelStore, TilesPartitionEachLevelInFileOrder) {
    TempDir dir;
    const Dataset dataset = make_dataset(dir);
    StoreOptions options;
    options.tile_size = 8;
    options.precision = Precision::fp32;
    const LevelStore store = LevelStore::build(dataset, dir / "store", options);
    EXPECT_EQ(store.tiles_x(0), 5u);
    EXPECT_EQ(store.tiles_y(0), 3u);
    for (std::size_t l = 0; l < store.level_count(); ++l) {
        const LevelSize size = store.level_size(l);
        std::vector<int> covered(size.texel_count(), 0);
        std::size_t next = 0;
        for (uint32_t ty = 0; ty < store.tiles_y(l); ++ty)
            for (uint32_t tx = 0; tx < store.tiles_x(l); ++tx) {
                const TileRect t = store.tile(l, tx, ty);
                EXPECT_EQ(t.first_texel, next) << "tiles are contiguous in file order";
                next += t.texel_count();
                // A tile's data is its texels row-major, each texel all samples.
                const auto* values = reinterpret_cast<const float*>(store.texel_data(l, t.first_texel));
                std::vector<float> texel(store.values_per_texel());
                for (uint32_t y = t.y0; y < t.y0 + t.height; ++y)
                    for (uint32_t x = t.x0; x < t.x0 + t.width; ++x) {
                        const std::size_t i = store.texel_index(l, x, y);
                        ++covered[std::size_t{y} * size.width + x];
                        store.read_texel(l, x, y, texel);
                        const std::size_t local = (y - t.y0) * t.width + (x - t.x0);
                        EXPECT_EQ(i, t.first_texel + local);
                        EXPECT_EQ(texel[5], values[local * store.values_per_texel() + 5]);
                    }
            }
        EXPECT_EQ(next, size.texel_count());
        for (int c : covered) ASSERT_EQ(c, 1);
    }
    EXPECT_THROW(store.tile(0, 5, 0), Error);
    EXPECT_THROW(store.texel_index(0, kWidth, 0), Error);
}

TEST(LevelStore, SmallMemoryBudgetGivesIdenticalBytes) {
    TempDir dir;
    const Dataset dataset = make_dataset(dir);
    StoreOptions big, small;
    small.memory_budget_bytes = 1;  // one image at a time
    small.threads = 2;
    const LevelStore a = LevelStore::build(dataset, dir / "a", big);
    const LevelStore b = LevelStore::build(dataset, dir / "b", small);
    for (std::size_t l = 0; l < a.level_count(); ++l) {
        const std::size_t bytes = a.level_size(l).texel_count() * a.values_per_texel() * 2;
        EXPECT_EQ(std::memcmp(a.texel_data(l, 0), b.texel_data(l, 0), bytes), 0) << "level " << l;
    }
    EXPECT_EQ(a.key(), b.key());
}

TEST(LevelStore, ReusedByContentKeyAndRebuiltWhenContentChanges) {
    TempDir dir;
    Dataset dataset = make_dataset(dir);
    bool reused = true;
    const fs::path first = LevelStore::open_or_build(dataset, dir / "cache", {}, {}, &reused).dir();
    EXPECT_FALSE(reused);
    const LevelStore again = LevelStore::open_or_build(dataset, dir / "cache", {}, {}, &reused);
    EXPECT_TRUE(reused);
    EXPECT_EQ(again.dir(), first);
    EXPECT_EQ(LevelStore::open(first).key(), again.key());
    // Other options, other bytes, other key.
    StoreOptions fp32;
    fp32.precision = Precision::fp32;
    EXPECT_NE(LevelStore::content_key(dataset, fp32), again.key());
    DatasetOptions srgb;
    srgb.decode = Decode::srgb;
    // (float EXR files are not affected by decode, but the key still records it.)
    EXPECT_NE(LevelStore::content_key(Dataset::open(dir / "data", srgb), {}), again.key());
    // One changed image changes the key.
    Image image = dataset.read_image(4);
    image.at(3, 3, 1) += 0.125f;
    write_image(dir / "data" / dataset.samples()[4].file, image, PixelFormat::float32);
    dataset = Dataset::open(dir / "data");
    LevelStore::open_or_build(dataset, dir / "cache", {}, {}, &reused);
    EXPECT_FALSE(reused);
    EXPECT_EQ(entries(dir / "cache"), 2u);
}

// A build killed with SIGKILL leaves its ".<key>.partial-<pid>-<n>" folder; the sweep removes those
// of processes that have ended (and of this process id: a restarted container's), keeps a running
// builder's, and announces the key to the caller before building.
TEST(LevelStore, AbandonedBuildsAreSweptAndTheKeyIsAnnouncedFirst) {
    TempDir dir;
    const fs::path cache = dir / "cache";
    const pid_t child = ::fork();
    if (child == 0) ::_exit(0);
    ASSERT_GT(child, 0);
    ::waitpid(child, nullptr, 0);  // an ended process: its id is free
    const std::string key(32, 'a');
    for (const std::string& name : {cat(".", key, ".partial-", child, "-17"), cat(".", key, ".partial-", ::getpid(), "-3"),
                                    cat(".", key, ".partial-", ::getppid(), "-5"), std::string("keep-me")}) {
        fs::create_directories(cache / name);
        test::write_file(cache / name / "level_0.bin", "x");
    }
    EXPECT_EQ(LevelStore::remove_abandoned_builds(cache), 2u);
    EXPECT_FALSE(fs::exists(cache / cat(".", key, ".partial-", child, "-17")));
    EXPECT_FALSE(fs::exists(cache / cat(".", key, ".partial-", ::getpid(), "-3")));
    EXPECT_TRUE(fs::exists(cache / cat(".", key, ".partial-", ::getppid(), "-5"))) << "a running builder's folder stays";
    EXPECT_TRUE(fs::exists(cache / "keep-me"));
    EXPECT_EQ(LevelStore::remove_abandoned_builds(dir / "absent"), 0u);

    test::write_bonn_dataset(dir / "data", kLights, kViews, 4, 4, PixelFormat::uint8, test::test_pattern);
    const Dataset dataset = Dataset::open(dir / "data");
    StoreCallbacks callbacks;
    std::string announced;
    callbacks.keyed = [&](const std::string& k) { announced = k; };
    callbacks.cancelled = [&] { return true; };  // the key comes before the build, which is cancelled at once
    EXPECT_THROW(LevelStore::open_or_build(dataset, cache, {}, callbacks), Cancelled);
    EXPECT_EQ(announced, LevelStore::content_key(dataset, {}));
}

TEST(LevelStore, FailedOrCancelledBuildLeavesNothing) {
    TempDir dir;
    const auto files = test::write_bonn_dataset(dir / "data", kLights, kViews, 9, 9, PixelFormat::uint8, test::test_pattern);
    write_image(files[4], Image(9, 8, 3), PixelFormat::uint8);  // wrong size, found during the build
    const Dataset dataset = Dataset::open(dir / "data");
    try {
        LevelStore::open_or_build(dataset, dir / "cache", {});
        ADD_FAILURE() << "expected the build to fail";
    } catch (const Error& e) {
        EXPECT_THAT(e.what(), ::testing::HasSubstr(files[4].string()));
    }
    EXPECT_EQ(entries(dir / "cache"), 0u) << "no partial store may remain";

    write_image(files[4], Image(9, 9, 3), PixelFormat::uint8);
    const Dataset fixed = Dataset::open(dir / "data");
    StoreCallbacks callbacks;
    std::size_t calls = 0;
    callbacks.cancelled = [&] { return ++calls > 3; };
    EXPECT_THROW(LevelStore::open_or_build(fixed, dir / "cache", {}, callbacks), Cancelled);
    EXPECT_EQ(entries(dir / "cache"), 0u);
    // Building into an existing folder is refused; opening a folder that is not a store names it.
    fs::create_directories(dir / "exists");
    EXPECT_THROW(LevelStore::build(fixed, dir / "exists", {}), Error);
    try {
        LevelStore::open(dir / "exists");
        ADD_FAILURE();
    } catch (const Error& e) {
        EXPECT_THAT(e.what(), ::testing::HasSubstr("store.json is missing"));
    }
}

TEST(LevelStore, DetectsTruncatedLevelFile) {
    TempDir dir;
    const Dataset dataset = make_dataset(dir);
    { LevelStore::build(dataset, dir / "store", {}); }
    fs::resize_file(dir / "store" / "level-0.bin", 100);
    try {
        LevelStore::open(dir / "store");
        ADD_FAILURE();
    } catch (const Error& e) {
        EXPECT_THAT(e.what(), ::testing::HasSubstr("level-0.bin: is 100 bytes"));
    }
}

}  // namespace
}  // namespace btf
