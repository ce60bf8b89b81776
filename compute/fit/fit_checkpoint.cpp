#include "fit/fit_checkpoint.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>

#include <xxhash.h>

#include "base/durable_file.h"
#include "base/error.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

constexpr uint32_t kRecordMagic = 0x454c4954;  // "TILE" in little-endian bytes

// The fixed part of a record, as written (host byte order: checkpoints never leave the host).
struct RecordHead {
    uint32_t magic, tile, texels, params, curve, halfway_texels;
    double sse, holdout_sse, seconds;
    uint64_t evaluations, iteration_sum;
    uint64_t terminations[kTerminationKinds];
};
static_assert(sizeof(RecordHead) == 24 + 24 + 16 + 8 * kTerminationKinds);

// The first key whose values differ, for the error message ("" when equal).
std::string first_difference(const nlohmann::json& a, const nlohmann::json& b) {
    for (const auto& [key, value] : a.items())
        if (!b.contains(key) || b[key] != value)
            return cat(key, " (checkpoint: ", b.contains(key) ? b[key].dump() : "absent", ", now: ", value.dump(), ")");
    for (const auto& [key, value] : b.items())
        if (!a.contains(key)) return cat(key, " (checkpoint: ", value.dump(), ", now: absent)");
    return {};
}


}  // namespace

FitCheckpoint::FitCheckpoint(fs::path dir, const nlohmann::json& fingerprint, bool resume) : dir_(std::move(dir)) {
    const fs::path manifest = dir_ / "fit.json";
    std::error_code ec;
    if (fs::exists(manifest, ec)) {
        nlohmann::json stored;
        try {
            std::ifstream in(manifest);
            stored = nlohmann::json::parse(in);
        } catch (const std::exception& e) {
            fail(manifest.string(), ": not a readable checkpoint (", e.what(), "); delete the folder to start over");
        }
        require(resume, dir_.string(),
                " holds an unfinished fit: pass --resume to continue it, or delete the folder to start over");
        require(stored.is_object() && stored.contains("version") && stored["version"].is_number_unsigned() &&
                    stored["version"].get<uint64_t>() == kCheckpointVersion,
                manifest.string(), ": checkpoint version ", stored.is_object() && stored.contains("version") ? stored["version"].dump() : "absent",
                " is not supported (this build writes ", kCheckpointVersion, ")");
        const nlohmann::json stored_fingerprint = stored.contains("fingerprint") && stored["fingerprint"].is_object()
                                                      ? stored["fingerprint"]
                                                      : nlohmann::json::object();
        const std::string diff = first_difference(fingerprint, stored_fingerprint);
        require(diff.empty(), dir_.string(), " is a checkpoint of a different fit: ", diff,
                "; run with the same dataset and settings, or delete the folder to start over");
        return;
    }
    require(!fs::exists(dir_, ec) || fs::is_directory(dir_, ec), dir_.string(), ": exists and is not a folder");
    fs::create_directories(dir_, ec);
    require(!ec, dir_.string(), ": cannot create the checkpoint folder: ", ec.message());
    for (const auto& entry : fs::directory_iterator(dir_))  // leftovers of a fit that never wrote fit.json
        if (entry.path().extension() == ".tiles") fs::remove(entry.path());
    write_json_durably(manifest, nlohmann::json{{"version", kCheckpointVersion}, {"fingerprint", fingerprint}});
}

fs::path FitCheckpoint::level_file(uint32_t level) const { return dir_ / cat("level_", level, ".tiles"); }

std::vector<TileRecord> FitCheckpoint::load(uint32_t level, std::size_t param_count) const {
    const fs::path file = level_file(level);
    std::vector<TileRecord> records;
    std::ifstream in(file, std::ios::binary);
    if (!in) return records;
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::size_t at = 0;
    while (at + sizeof(RecordHead) + 8 <= bytes.size()) {
        RecordHead head;
        std::memcpy(&head, bytes.data() + at, sizeof head);
        if (head.magic != kRecordMagic || (!records.empty() && head.tile <= records.back().tile)) break;
        const std::size_t values = std::size_t{head.texels} * head.params + head.curve;
        const std::size_t size = sizeof head + values * sizeof(double);
        if (at + size + 8 > bytes.size()) break;
        uint64_t checksum;
        std::memcpy(&checksum, bytes.data() + at + size, 8);
        if (XXH3_64bits(bytes.data() + at, size) != checksum) break;
        require(head.params == param_count, file.string(), ": tile ", head.tile, " has ", head.params,
                " parameters per texel, the fit has ", param_count);
        TileRecord r;
        r.tile = head.tile, r.halfway_texels = head.halfway_texels, r.sse = head.sse, r.holdout_sse = head.holdout_sse, r.seconds = head.seconds;
        r.evaluations = head.evaluations, r.iteration_sum = head.iteration_sum;
        std::copy(std::begin(head.terminations), std::end(head.terminations), r.terminations.begin());
        r.params.resize(std::size_t{head.texels} * head.params);
        r.curve.resize(head.curve);
        std::memcpy(r.params.data(), bytes.data() + at + sizeof head, r.params.size() * sizeof(double));
        std::memcpy(r.curve.data(), bytes.data() + at + sizeof head + r.params.size() * sizeof(double),
                    r.curve.size() * sizeof(double));
        records.push_back(std::move(r));
        at += size + 8;
    }
    if (at < bytes.size()) {  // a torn or corrupt tail: those tiles are fitted again
        in.close();
        fs::resize_file(file, at);
    }
    return records;
}

namespace {

// One record as written: head, parameters, curve, checksum.
std::vector<char> encode_record(const TileRecord& r, std::size_t param_count) {
    require(param_count > 0 && r.params.size() % param_count == 0, "checkpoint: tile ", r.tile, " holds ", r.params.size(),
            " values, not a multiple of ", param_count, " parameters");
    RecordHead head{};
    head.magic = kRecordMagic, head.tile = r.tile;
    head.texels = uint32_t(r.params.size() / param_count), head.params = uint32_t(param_count);
    head.curve = uint32_t(r.curve.size()), head.halfway_texels = r.halfway_texels;
    head.sse = r.sse, head.holdout_sse = r.holdout_sse, head.seconds = r.seconds, head.evaluations = r.evaluations, head.iteration_sum = r.iteration_sum;
    std::copy(r.terminations.begin(), r.terminations.end(), std::begin(head.terminations));
    const std::size_t size = sizeof head + (r.params.size() + r.curve.size()) * sizeof(double);
    std::vector<char> out(size + 8);
    std::memcpy(out.data(), &head, sizeof head);
    std::memcpy(out.data() + sizeof head, r.params.data(), r.params.size() * sizeof(double));
    std::memcpy(out.data() + sizeof head + r.params.size() * sizeof(double), r.curve.data(), r.curve.size() * sizeof(double));
    const uint64_t checksum = XXH3_64bits(out.data(), size);
    std::memcpy(out.data() + size, &checksum, 8);
    return out;
}


nlohmann::json read_fingerprint(const fs::path& dir) {
    const fs::path manifest = dir / "fit.json";
    std::ifstream in(manifest);
    require(bool(in), manifest.string(), ": missing (not a checkpoint folder, or nothing recorded yet)");
    try {
        return nlohmann::json::parse(in).at("fingerprint");
    } catch (const std::exception& e) {
        fail(manifest.string(), ": not a readable checkpoint (", e.what(), ")");
    }
}

}  // namespace

void FitCheckpoint::append(uint32_t level, const TileRecord& r, std::size_t param_count) const {
    const std::vector<char> record = encode_record(r, param_count);
    append_durably(level_file(level), std::string_view(record.data(), record.size()));
}

void FitCheckpoint::write_level(uint32_t level, const std::vector<TileRecord>& records, std::size_t param_count) const {
    std::vector<char> bytes;
    for (const TileRecord& r : records) {
        const std::vector<char> one = encode_record(r, param_count);
        bytes.insert(bytes.end(), one.begin(), one.end());
    }
    write_file_durably(level_file(level), std::string_view(bytes.data(), bytes.size()));
}

void merge_shard_records(const fs::path& checkpoint_dir, uint32_t level, uint32_t tiles, const std::vector<fs::path>& shard_dirs,
                         std::size_t param_count) {
    require(!shard_dirs.empty(), "level ", level, ": no shards to merge");
    for (std::size_t s = 0; s < shard_dirs.size(); ++s)
        require(fs::exists(shard_dirs[s] / "fit.json"), "level ", level, " is not finished: shard ", s, " has not run yet (nothing in ",
                shard_dirs[s].string(), ")");
    const nlohmann::json fingerprint = read_fingerprint(shard_dirs[0]);
    std::vector<std::optional<TileRecord>> by_tile(tiles);
    const auto shards = uint32_t(shard_dirs.size());
    for (uint32_t s = 0; s < shards; ++s) {
        const FitCheckpoint shard(shard_dirs[s], fingerprint, true);  // the same fit, or an error naming the difference
        for (TileRecord& r : shard.load(level, param_count)) {
            require(r.tile < tiles && r.tile % shards == s, shard_dirs[s].string(), ": level ", level, " tile ", r.tile,
                    " is not one of shard ", s, "'s tiles (", shards, " shards of ", tiles, " tiles)");
            by_tile[r.tile] = std::move(r);
        }
    }
    std::vector<TileRecord> records;
    for (uint32_t t = 0; t < tiles; ++t) {
        require(by_tile[t].has_value(), "level ", level, " tile ", t, " is not finished: shard ", t % shards, " (",
                shard_dirs[t % shards].string(), ") has not fitted it yet");
        records.push_back(std::move(*by_tile[t]));
    }
    FitCheckpoint(checkpoint_dir, fingerprint, true).write_level(level, records, param_count);
}

void FitCheckpoint::remove() const {
    std::error_code ec;
    fs::remove_all(dir_, ec);
}

}  // namespace btf
