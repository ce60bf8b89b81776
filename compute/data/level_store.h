// The level store: a dataset's mipmap pyramid transposed to texel-major order, on disk, memory-mapped.
//
// The fitter works one texel (and one tile of texels) at a time and needs every direction sample of
// a texel together, while a dataset holds one image per direction. Building the store reads each
// direction image once, builds its Lanczos-3 pyramid (pyramid.h) and scatters it into one file per
// level, so that later fits read contiguous memory. It is built once per dataset and reused: stores
// are keyed by a content hash of the dataset's files and the options that change the bytes.
//
// On-disk layout (format version 1, see proto/level-store.md): a folder holding store.json
// (metadata, written last: a folder without it is not a store) and level-<l>.bin for every level,
// level 0 the finest. A level file is the level's texels in tile order (tiles of tile_size^2 texels,
// row-major over tiles; within a tile row-major; edge tiles are smaller), and each texel is its
// sample_count() samples, each `channels` values (R, G, B), in the store's precision, native
// little-endian: value(texel, sample, c) at index (texel * samples + sample) * channels + c.
//
// Building is out of core: at most `memory_budget_bytes` of direction pyramids are held at once, so
// a 256x256, 6561-image dataset builds in well under 2 GB of resident memory. A build writes into a
// temporary folder beside its target and renames it into place when complete: an error or a cancel
// leaves nothing behind.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "data/dataset.h"
#include "data/pyramid.h"
#include "model/precision.h"

namespace btf {

struct StoreOptions {
    Precision precision = Precision::fp16;
    uint32_t tile_size = 32;
    // Upper bound on the float pyramids of the direction images held in memory at once.
    std::size_t memory_budget_bytes = std::size_t{512} << 20;
    // Threads that decode and resample images; 0: one per hardware thread.
    unsigned threads = 0;
};

struct StoreCallbacks {
    // Called (from any thread, serialised) as images are ingested.
    std::function<void(std::size_t done, std::size_t total)> progress;
    // Polled between images and while each is read and decoded; returning true cancels the build
    // (btf::Cancelled is thrown).
    std::function<bool()> cancelled;
    // open_or_build: called with the store's content key once it is known, before the store is
    // opened or built (the server records it on the job, so that deleting the dataset removes the
    // store whatever became of the job).
    std::function<void(const std::string& key)> keyed;
};

// A tile of a level: its texel rectangle and where its texels start in the level's file order.
struct TileRect {
    uint32_t x0 = 0, y0 = 0, width = 0, height = 0;
    std::size_t first_texel = 0;
    std::size_t texel_count() const { return std::size_t{width} * height; }
};

class LevelStore {
public:
    // 32 hex digits (XXH3-128) over the format version, the options that change the stored bytes
    // (precision, tile size, decode) and, per sample, its directions, intensity and file bytes.
    static std::string content_key(const Dataset& dataset, const StoreOptions& options);

    // Builds a store of the dataset in `dir`, which must not exist yet.
    static LevelStore build(const Dataset& dataset, const std::filesystem::path& dir, const StoreOptions& options,
                            const StoreCallbacks& callbacks = {});
    // The store of the dataset under cache_root/<content key>, built there first when absent.
    // *reused (when given) tells which happened.
    static LevelStore open_or_build(const Dataset& dataset, const std::filesystem::path& cache_root,
                                    const StoreOptions& options, const StoreCallbacks& callbacks = {},
                                    bool* reused = nullptr);
    // Opens a complete store folder; throws btf::Error naming what is missing or inconsistent.
    static LevelStore open(const std::filesystem::path& dir);
    // Removes the folders of builds that never finished under cache_root (".<key>.partial-<pid>-<n>",
    // left by a process killed while building) whose process is no longer running, or is this one
    // (a container restarts with the same process id); returns how many. Call it before this process
    // builds a store.
    static std::size_t remove_abandoned_builds(const std::filesystem::path& cache_root);

    LevelStore(LevelStore&&) noexcept;
    LevelStore& operator=(LevelStore&&) noexcept;
    ~LevelStore();

    const std::filesystem::path& dir() const { return dir_; }
    const std::string& key() const { return key_; }
    const std::string& dataset_name() const { return dataset_name_; }
    Precision precision() const { return precision_; }
    uint32_t tile_size() const { return tile_size_; }
    uint32_t channels() const { return channels_; }
    std::size_t sample_count() const { return lights_.size(); }
    std::size_t values_per_texel() const { return sample_count() * channels_; }
    // Per sample: the light and view direction (tangent frame, unit).
    std::span<const Vec3> sample_lights() const { return lights_; }
    std::span<const Vec3> sample_views() const { return views_; }

    std::size_t level_count() const { return levels_.size(); }
    LevelSize level_size(std::size_t level) const;
    uint32_t tiles_x(std::size_t level) const;
    uint32_t tiles_y(std::size_t level) const;
    TileRect tile(std::size_t level, uint32_t tx, uint32_t ty) const;
    // Index of texel (x, y) in the level's file order.
    std::size_t texel_index(std::size_t level, uint32_t x, uint32_t y) const;

    // Raw stored values (precision()) of consecutive texels in file order: a tile is
    // texel_data(level, tile.first_texel) .. + tile.texel_count() * values_per_texel() values.
    const std::byte* texel_data(std::size_t level, std::size_t first_texel) const;
    // One texel's values converted to float (out.size() == values_per_texel()).
    void read_texel(std::size_t level, uint32_t x, uint32_t y, std::span<float> out) const;
    // The image of one sample at one level, gathered from the texel-major data (slow; for reports).
    Image sample_image(std::size_t level, std::size_t sample) const;
    // Bytes of all level files.
    std::size_t total_bytes() const;
    std::string summary() const;

private:
    static LevelStore build_keyed(const Dataset& dataset, const std::filesystem::path& dir, const StoreOptions& options,
                                  const StoreCallbacks& callbacks, const std::string& key);
    LevelStore() = default;
    struct Level {
        LevelSize size;
        void* map = nullptr;
        std::size_t bytes = 0;
    };
    std::filesystem::path dir_;
    std::string key_, dataset_name_;
    Precision precision_ = Precision::fp16;
    uint32_t tile_size_ = 0, channels_ = 3;
    std::vector<Vec3> lights_, views_;
    std::vector<Level> levels_;
};

// The default folder for cached stores: $BTF_CACHE_DIR, else $XDG_CACHE_HOME/btf/stores, else
// ~/.cache/btf/stores.
std::filesystem::path default_store_cache();

}  // namespace btf
