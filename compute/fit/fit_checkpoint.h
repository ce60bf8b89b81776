// Durable progress of a fit (proto/checkpoint.md): after every tile the fitter appends the tile's
// final parameters and statistics to its level's record file, so an interrupted fit (Ctrl-C, a
// crash, a server restart) resumes at the first unfinished tile and, because a tile's fit depends
// only on values that are either recorded or recomputed deterministically (its start, its parents,
// its neighbours' starting values), ends with the same model, bit for bit.
//
// A folder holds `fit.json` (format version and the fingerprint: every setting and input that
// changes the result) and `level_<L>.tiles` per level begun. Records are appended and flushed with
// fsync; each carries a checksum, so a record torn by a crash is detected and dropped (with the
// ones after it) on resume. Nothing else is ever rewritten in place.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "fit/lbfgs.h"

namespace btf {

inline constexpr uint32_t kCheckpointVersion = 1;

// One finished tile.
struct TileRecord {
    uint32_t tile = 0;                 // index in the level's raster order of tiles
    std::vector<double> params;        // the tile's texels (row-major inside the tile) x P, final
    double sse = 0;                    // E_b summed over the tile's texels at params
    double holdout_sse = 0;            // the same on the held-out samples
    double seconds = 0;                // time the tile took
    uint64_t evaluations = 0, iteration_sum = 0;
    std::array<uint64_t, kTerminationKinds> terminations{};
    uint32_t halfway_texels = 0;       // texels the halfway guard replaced (FitOptions::halfway_guard)
    std::vector<double> curve;         // the tile's objective summed over its texels after each round
    // Per texel, E_b at params on the training and the held-out samples: kept in memory for the angle
    // warm-up's per-texel choice (FitOptions::angle_warmup), not recorded (empty when read back).
    std::vector<double> texel_sse, texel_holdout_sse;
};

class FitCheckpoint {
public:
    // Opens `dir` for a fit with this fingerprint. resume = false: the folder must not hold an
    // unfinished fit (throws btf::Error saying to pass --resume or discard it), and a fresh one is
    // begun. resume = true: the folder's fingerprint must equal this one (throws naming the first
    // setting that differs); a folder that does not exist starts a fresh fit.
    FitCheckpoint(std::filesystem::path dir, const nlohmann::json& fingerprint, bool resume);

    const std::filesystem::path& dir() const { return dir_; }
    // The records of a level, in the order written (tile indices increasing), as far as they are
    // intact; a torn or corrupt tail is cut off the file. `param_count` is checked against every record.
    std::vector<TileRecord> load(uint32_t level, std::size_t param_count) const;
    // Appends one record (param_count parameters per texel) to the level's file and makes it
    // durable before returning.
    void append(uint32_t level, const TileRecord& record, std::size_t param_count) const;
    // Replaces the level's file by these records, atomically (written beside it, made durable,
    // renamed into place): a merge of shards.
    void write_level(uint32_t level, const std::vector<TileRecord>& records, std::size_t param_count) const;
    // Deletes the folder: the fit is complete and its model written.
    void remove() const;

private:
    std::filesystem::path level_file(uint32_t level) const;
    std::filesystem::path dir_;
};

// Tile-sharded fits (FitOptions::shard): shard s of `shard_dirs.size()` holds the records of the
// level's tiles t with t % shards == s, in a checkpoint folder of its own. Checks that every shard is
// of the same fit (the same fingerprint) and that every one of the level's `tiles` tiles is there,
// then writes them, in tile order, as the level's file of the checkpoint at `checkpoint_dir`
// (created with that fingerprint when absent), atomically. Throws btf::Error naming a missing tile
// and the shard that owes it. Merging again gives the same file.
void merge_shard_records(const std::filesystem::path& checkpoint_dir, uint32_t level, uint32_t tiles,
                         const std::vector<std::filesystem::path>& shard_dirs, std::size_t param_count);

}  // namespace btf
