#include "data/level_store.h"

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <mutex>
#include <random>
#include <string_view>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <Imath/half.h>
#include <nlohmann/json.hpp>
#include <xxhash.h>

#include "base/durable_file.h"
#include "base/error.h"
#include "base/parallel.h"

namespace btf {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kFormatVersion = 1;
constexpr const char* kMetadataFile = "store.json";

std::string level_file_name(std::size_t level) { return cat("level-", level, ".bin"); }

// Tile geometry of a level, shared by the writer and the reader.
struct TileGrid {
    LevelSize size;
    uint32_t tile;
    uint32_t tiles_x() const { return (size.width + tile - 1) / tile; }
    uint32_t tiles_y() const { return (size.height + tile - 1) / tile; }
    TileRect rect(uint32_t tx, uint32_t ty) const {
        TileRect r;
        r.x0 = tx * tile;
        r.y0 = ty * tile;
        r.width = std::min(tile, size.width - r.x0);
        r.height = std::min(tile, size.height - r.y0);
        // Every tile row above is tile texels high and spans the full width.
        r.first_texel = std::size_t{r.y0} * size.width + std::size_t{r.x0} * r.height;
        return r;
    }
    std::size_t index(uint32_t x, uint32_t y) const {
        const TileRect r = rect(x / tile, y / tile);
        return r.first_texel + std::size_t{y - r.y0} * r.width + (x - r.x0);
    }
};

class UniqueFd {
public:
    explicit UniqueFd(int fd) : fd_(fd) {}
    ~UniqueFd() {
        if (fd_ >= 0) ::close(fd_);
    }
    UniqueFd(const UniqueFd&) = delete;
    UniqueFd& operator=(const UniqueFd&) = delete;
    int get() const { return fd_; }

private:
    int fd_;
};

void write_all(int fd, const void* data, std::size_t bytes, std::size_t offset, const fs::path& file) {
    const auto* p = static_cast<const char*>(data);
    while (bytes > 0) {
        const ssize_t n = ::pwrite(fd, p, bytes, static_cast<off_t>(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) fail(file.string(), ": write failed (", std::strerror(errno), ")");
        p += n;
        bytes -= static_cast<std::size_t>(n);
        offset += static_cast<std::size_t>(n);
    }
}

std::string hex128(XXH128_hash_t h) {
    char buffer[33];
    std::snprintf(buffer, sizeof buffer, "%016llx%016llx", static_cast<unsigned long long>(h.high64),
                  static_cast<unsigned long long>(h.low64));
    return buffer;
}

json vec_json(const Vec3& v) { return json::array({v.x, v.y, v.z}); }

// Removes a folder unless dismissed: a failed or cancelled build leaves nothing behind.
class RemoveOnFailure {
public:
    explicit RemoveOnFailure(fs::path dir) : dir_(std::move(dir)) {}
    ~RemoveOnFailure() {
        if (!dir_.empty()) {
            std::error_code ec;
            fs::remove_all(dir_, ec);
        }
    }
    RemoveOnFailure(const RemoveOnFailure&) = delete;
    RemoveOnFailure& operator=(const RemoveOnFailure&) = delete;
    void dismiss() { dir_.clear(); }

private:
    fs::path dir_;
};

// A build in progress lives in ".<key>.partial-<pid>-<n>" beside its store's folder; the process id
// tells remove_abandoned_builds whether its builder still runs.
constexpr std::string_view kPartialMarker = ".partial-";

fs::path temporary_sibling(const fs::path& dir) {
    std::random_device rd;
    return dir.parent_path() / cat(".", dir.filename().string(), kPartialMarker, getpid(), "-", rd() % 1000000);
}

}  // namespace

std::string LevelStore::content_key(const Dataset& dataset, const StoreOptions& options) {
    std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> state(XXH3_createState(), XXH3_freeState);
    require(state != nullptr, "out of memory creating a hash state");
    XXH3_128bits_reset(state.get());
    auto feed = [&](const void* p, std::size_t n) { XXH3_128bits_update(state.get(), p, n); };
    auto feed_text = [&](const std::string& s) {
        const uint64_t n = s.size();
        feed(&n, sizeof n);
        feed(s.data(), s.size());
    };
    // The colours only where chosen: the keys of stores built before the choice existed stay valid.
    feed_text(cat("btf-level-store ", kFormatVersion, " ", precision_name(options.precision), " tile ", options.tile_size,
                  " decode ", dataset.decode() == Decode::srgb ? "srgb" : "stored",
                  dataset.colours() == Colours::automatic ? std::string() : cat(" colours ", colours_name(dataset.colours()))));
    dataset.feed_content(feed);
    return hex128(XXH3_128bits_digest(state.get()));
}

LevelStore LevelStore::build(const Dataset& dataset, const fs::path& dir, const StoreOptions& options,
                             const StoreCallbacks& callbacks) {
    return build_keyed(dataset, dir, options, callbacks, content_key(dataset, options));
}

LevelStore LevelStore::build_keyed(const Dataset& dataset, const fs::path& dir, const StoreOptions& options,
                                   const StoreCallbacks& callbacks, const std::string& key) {
    require(options.tile_size > 0, "store tile size must be positive");
    require(!fs::exists(dir), dir.string(), ": already exists (a store is built into a new folder)");
    const fs::path temp = temporary_sibling(dir);
    fs::create_directories(temp);
    RemoveOnFailure cleanup(temp);

    const auto sizes = pyramid_level_sizes(dataset.width(), dataset.height());
    const std::size_t samples = dataset.sample_count();
    const uint32_t channels = Dataset::channels();
    const std::size_t bpv = bytes_per_value(options.precision);

    // How many direction images' pyramids fit in the budget at once.
    std::size_t pyramid_floats = 0;
    for (const LevelSize& s : sizes) pyramid_floats += s.texel_count() * channels;
    const std::size_t chunk =
        std::clamp<std::size_t>(options.memory_budget_bytes / (pyramid_floats * sizeof(float)), 1, samples);

    std::vector<TileGrid> grids;
    std::vector<std::unique_ptr<UniqueFd>> files;
    for (std::size_t l = 0; l < sizes.size(); ++l) {
        grids.push_back({sizes[l], options.tile_size});
        const fs::path file = temp / level_file_name(l);
        int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        require(fd >= 0, file.string(), ": cannot create (", std::strerror(errno), ")");
        files.push_back(std::make_unique<UniqueFd>(fd));
        const std::size_t bytes = sizes[l].texel_count() * samples * channels * bpv;
        require(::ftruncate(fd, static_cast<off_t>(bytes)) == 0, file.string(), ": cannot size to ", bytes,
                " bytes (", std::strerror(errno), ")");
    }

    // Chunk buffers, per level texel-major over the chunk's samples:
    // buffer[l][(file_texel * chunk + (sample - first)) * channels + c].
    std::vector<std::vector<float>> buffers(sizes.size());
    for (std::size_t l = 0; l < sizes.size(); ++l) buffers[l].resize(sizes[l].texel_count() * chunk * channels);
    std::vector<Imath::half> half_run(chunk * channels);

    std::mutex callback_mutex;
    std::size_t done = 0;
    // Polled between images and inside each image's read (a large one is not decoded to its end).
    const std::function<bool()> cancelled = [&] {
        std::lock_guard lock(callback_mutex);
        return callbacks.cancelled && callbacks.cancelled();
    };
    for (std::size_t first = 0; first < samples; first += chunk) {
        const std::size_t count = std::min(chunk, samples - first);
        // Each image into its own slot of the chunk's buffers: the bodies share only the callbacks.
        dataset.read_images(first, count, options.threads, cancelled, [&](std::size_t s, Image& image) {
            if (cancelled()) throw Cancelled();
            const auto pyramid = build_pyramid(std::move(image));
            const std::size_t slot = s - first;
            for (std::size_t l = 0; l < pyramid.size(); ++l) {
                const Image& img = pyramid[l];
                float* buffer = buffers[l].data();
                for (uint32_t y = 0; y < img.height; ++y)
                    for (uint32_t x = 0; x < img.width; ++x) {
                        const std::size_t t = grids[l].index(x, y);
                        std::memcpy(buffer + (t * chunk + slot) * channels, &img.pixels[(std::size_t{y} * img.width + x) * channels],
                                    channels * sizeof(float));
                    }
            }
            std::lock_guard lock(callback_mutex);
            ++done;
            if (callbacks.progress) callbacks.progress(done, samples);
        });

        // Each texel's run of this chunk's samples is contiguous in the file.
        for (std::size_t l = 0; l < sizes.size(); ++l) {
            const fs::path file = temp / level_file_name(l);
            const float* buffer = buffers[l].data();
            const std::size_t run = count * channels;
            for (std::size_t t = 0; t < sizes[l].texel_count(); ++t) {
                // A run per texel: for images of millions of texels in small chunks this loop is the
                // build's longest, so a cancel is honoured inside it too.
                if (t % 65536 == 65535 && cancelled()) throw Cancelled();
                const float* src = buffer + t * chunk * channels;
                const std::size_t offset = (t * samples + first) * channels * bpv;
                if (options.precision == Precision::fp32) {
                    write_all(files[l]->get(), src, run * sizeof(float), offset, file);
                } else {
                    for (std::size_t k = 0; k < run; ++k) half_run[k] = Imath::half(src[k]);
                    write_all(files[l]->get(), half_run.data(), run * sizeof(Imath::half), offset, file);
                }
            }
        }
    }
    for (std::size_t l = 0; l < files.size(); ++l)
        require(::fsync(files[l]->get()) == 0, (temp / level_file_name(l)).string(), ": fsync failed");
    files.clear();

    json meta;
    meta["format"] = "btf-level-store";
    meta["version"] = kFormatVersion;
    meta["key"] = key;
    meta["dataset"] = {{"name", dataset.name()},
                       {"path", fs::absolute(dataset.path()).string()},
                       {"width", dataset.width()},
                       {"height", dataset.height()},
                       {"decode", dataset.decode() == Decode::srgb ? "srgb" : "stored"},
                       {"colours", colours_name(dataset.colours())}};
    meta["precision"] = precision_name(options.precision);
    meta["tile_size"] = options.tile_size;
    meta["channels"] = channels;
    json sample_list = json::array();
    for (std::size_t i = 0; i < samples; ++i)
        sample_list.push_back({{"light", vec_json(dataset.light_of(i))}, {"view", vec_json(dataset.view_of(i))}});
    meta["samples"] = std::move(sample_list);
    json level_list = json::array();
    for (std::size_t l = 0; l < sizes.size(); ++l)
        level_list.push_back({{"width", sizes[l].width}, {"height", sizes[l].height}, {"file", level_file_name(l)}});
    meta["levels"] = std::move(level_list);
    write_json_durably(temp / kMetadataFile, meta);

    fs::rename(temp, dir);
    cleanup.dismiss();
    sync_folder(dir.parent_path());  // the rename too: the store is there after a power loss
    return open(dir);
}

LevelStore LevelStore::open_or_build(const Dataset& dataset, const fs::path& cache_root, const StoreOptions& options,
                                     const StoreCallbacks& callbacks, bool* reused) {
    const std::string key = content_key(dataset, options);
    if (callbacks.keyed) callbacks.keyed(key);
    const fs::path dir = cache_root / key;
    if (fs::exists(dir / kMetadataFile)) {
        if (reused) *reused = true;
        return open(dir);
    }
    fs::create_directories(cache_root);
    if (reused) *reused = false;
    try {
        return build_keyed(dataset, dir, options, callbacks, key);
    } catch (const std::exception&) {
        // Another process or thread may have finished the same store first (our rename into its
        // place then fails): use it.
        if (fs::exists(dir / kMetadataFile)) return open(dir);
        throw;
    }
}

std::size_t LevelStore::remove_abandoned_builds(const fs::path& cache_root) {
    std::error_code ec;
    std::size_t removed = 0;
    for (const auto& entry : fs::directory_iterator(cache_root, ec)) {
        const std::string name = entry.path().filename().string();
        const std::size_t at = name.rfind(kPartialMarker);
        if (name.empty() || name[0] != '.' || at == std::string::npos) continue;
        const std::string rest = name.substr(at + kPartialMarker.size());  // "<pid>-<n>" (temporary_sibling)
        const long pid = std::strtol(rest.c_str(), nullptr, 10);
        if (pid > 0 && pid != long(::getpid()) && (::kill(pid_t(pid), 0) == 0 || errno == EPERM)) continue;  // still building
        fs::remove_all(entry.path(), ec);
        if (!ec) ++removed;
    }
    return removed;
}

LevelStore LevelStore::open(const fs::path& dir) {
    const fs::path meta_file = dir / kMetadataFile;
    require(fs::is_regular_file(meta_file), dir.string(), ": not a level store (", kMetadataFile, " is missing)");
    json meta;
    try {
        std::ifstream in(meta_file);
        meta = json::parse(in);
    } catch (const json::exception& e) {
        fail(meta_file.string(), ": cannot parse (", e.what(), ")");
    }
    LevelStore store;
    try {
        require(meta.at("format") == "btf-level-store", meta_file.string(), ": not a level store");
        require(meta.at("version") == kFormatVersion, meta_file.string(), ": format version ", meta.at("version").dump(),
                " is not supported (this build reads version ", kFormatVersion, ")");
        store.dir_ = dir;
        store.key_ = meta.at("key").get<std::string>();
        store.dataset_name_ = meta.at("dataset").at("name").get<std::string>();
        const auto precision = parse_precision(meta.at("precision").get<std::string>());
        require(precision.has_value(), meta_file.string(), ": unknown precision ", meta.at("precision").dump());
        store.precision_ = *precision;
        store.tile_size_ = meta.at("tile_size").get<uint32_t>();
        store.channels_ = meta.at("channels").get<uint32_t>();
        require(store.tile_size_ > 0 && store.channels_ > 0, meta_file.string(), ": tile size and channels must be positive");
        for (const auto& s : meta.at("samples")) {
            const auto& l = s.at("light");
            const auto& v = s.at("view");
            store.lights_.emplace_back(l.at(0).get<double>(), l.at(1).get<double>(), l.at(2).get<double>());
            store.views_.emplace_back(v.at(0).get<double>(), v.at(1).get<double>(), v.at(2).get<double>());
        }
        require(!store.lights_.empty(), meta_file.string(), ": no samples");
        for (const auto& lv : meta.at("levels")) {
            Level level;
            level.size = {lv.at("width").get<uint32_t>(), lv.at("height").get<uint32_t>()};
            const fs::path file = dir / lv.at("file").get<std::string>();
            level.bytes = level.size.texel_count() * store.values_per_texel() * bytes_per_value(store.precision_);
            std::error_code ec;
            const auto actual = fs::file_size(file, ec);
            require(!ec, file.string(), ": missing");
            require(actual == level.bytes, file.string(), ": is ", actual, " bytes, expected ", level.bytes);
            UniqueFd fd(::open(file.c_str(), O_RDONLY | O_CLOEXEC));
            require(fd.get() >= 0, file.string(), ": cannot open (", std::strerror(errno), ")");
            level.map = ::mmap(nullptr, level.bytes, PROT_READ, MAP_SHARED, fd.get(), 0);
            require(level.map != MAP_FAILED, file.string(), ": cannot map (", std::strerror(errno), ")");
            store.levels_.push_back(level);
        }
        require(!store.levels_.empty(), meta_file.string(), ": no levels");
    } catch (const json::exception& e) {
        fail(meta_file.string(), ": malformed (", e.what(), ")");
    }
    return store;
}

LevelStore::LevelStore(LevelStore&& o) noexcept
    : dir_(std::move(o.dir_)),
      key_(std::move(o.key_)),
      dataset_name_(std::move(o.dataset_name_)),
      precision_(o.precision_),
      tile_size_(o.tile_size_),
      channels_(o.channels_),
      lights_(std::move(o.lights_)),
      views_(std::move(o.views_)),
      levels_(std::move(o.levels_)) {
    o.levels_.clear();
}

LevelStore& LevelStore::operator=(LevelStore&& o) noexcept {
    if (this != &o) {
        this->~LevelStore();
        new (this) LevelStore(std::move(o));
    }
    return *this;
}

LevelStore::~LevelStore() {
    for (Level& l : levels_)
        if (l.map) ::munmap(l.map, l.bytes);
    levels_.clear();
}

LevelSize LevelStore::level_size(std::size_t level) const { return levels_.at(level).size; }
uint32_t LevelStore::tiles_x(std::size_t level) const { return TileGrid{level_size(level), tile_size_}.tiles_x(); }
uint32_t LevelStore::tiles_y(std::size_t level) const { return TileGrid{level_size(level), tile_size_}.tiles_y(); }

TileRect LevelStore::tile(std::size_t level, uint32_t tx, uint32_t ty) const {
    require(tx < tiles_x(level) && ty < tiles_y(level), "tile (", tx, ", ", ty, ") is outside level ", level);
    return TileGrid{level_size(level), tile_size_}.rect(tx, ty);
}

std::size_t LevelStore::texel_index(std::size_t level, uint32_t x, uint32_t y) const {
    const LevelSize s = level_size(level);
    require(x < s.width && y < s.height, "texel (", x, ", ", y, ") is outside level ", level, " (", s.width, "x", s.height, ")");
    return TileGrid{s, tile_size_}.index(x, y);
}

const std::byte* LevelStore::texel_data(std::size_t level, std::size_t first_texel) const {
    const Level& l = levels_.at(level);
    require(first_texel < l.size.texel_count(), "texel ", first_texel, " is outside level ", level);
    return static_cast<const std::byte*>(l.map) + first_texel * values_per_texel() * bytes_per_value(precision_);
}

void LevelStore::read_texel(std::size_t level, uint32_t x, uint32_t y, std::span<float> out) const {
    require(out.size() == values_per_texel(), "read_texel: output holds ", out.size(), " values, a texel has ",
            values_per_texel());
    const std::byte* p = texel_data(level, texel_index(level, x, y));
    if (precision_ == Precision::fp32) {
        std::memcpy(out.data(), p, out.size() * sizeof(float));
    } else {
        const auto* h = reinterpret_cast<const Imath::half*>(p);
        for (std::size_t i = 0; i < out.size(); ++i) out[i] = h[i];
    }
}

Image LevelStore::sample_image(std::size_t level, std::size_t sample) const {
    require(sample < sample_count(), "sample ", sample, " is out of range (the store has ", sample_count(), ")");
    const LevelSize s = level_size(level);
    Image image(s.width, s.height, channels_);
    std::vector<float> texel(values_per_texel());
    for (uint32_t y = 0; y < s.height; ++y)
        for (uint32_t x = 0; x < s.width; ++x) {
            read_texel(level, x, y, texel);
            for (uint32_t c = 0; c < channels_; ++c) image.at(x, y, c) = texel[sample * channels_ + c];
        }
    return image;
}

std::size_t LevelStore::total_bytes() const {
    std::size_t n = 0;
    for (const Level& l : levels_) n += l.bytes;
    return n;
}

std::string LevelStore::summary() const {
    const LevelSize s0 = level_size(0);
    return cat(dataset_name_, ": ", level_count(), " levels (", s0.width, "x", s0.height, " to 1x1), ", sample_count(),
               " samples x ", channels_, " channels, ", precision_name(precision_), ", tiles of ", tile_size_, "^2, ",
               total_bytes() >> 20, " MiB in ", dir_.string());
}

fs::path default_store_cache() {
    if (const char* d = std::getenv("BTF_CACHE_DIR"); d && *d) return d;
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "btf" / "stores";
    if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache" / "btf" / "stores";
    return fs::temp_directory_path() / "btf-stores";
}

}  // namespace btf
