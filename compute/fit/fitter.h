// The fitting pipeline (thesis chapter 3): coarse to fine over a level store's mipmap pyramid, every
// texel's SRBF model optimised by batched L-BFGS (lbfgs.h) with the objective on the Vulkan device,
// tile by tile, each finer level started from its parent texels (so children inherit their parent's
// lobe order), with the mipmap and smoothness terms (eqs. 3.13-3.15).
//
// The objective of a texel x at level l is
//   E = E_b(x) / (3 S_w)  +  c_mip |x - parent|^2  +  c_smooth sum_{n in 5x5 window} |x - x_n|^2
// with E_b normalised by the weighted sample count so that c_mip and c_smooth do not depend on the
// dataset's size; parent is the texel (x/2, y/2) of level l + 1 (final values) and x_n are the
// neighbours' values from the previous sweep (at the start of a level: their starting values),
// so that tiles are independent within a sweep. The differences are taken in the optimiser's
// variables (srbf_layout.h).
//
// The coarsest level starts from a fixed spread of lobes with least-squares amplitudes, optionally
// refined by EM (em_start.h; not the default: measured worse, see FitOptions::em_iterations).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <vector>

#include "data/level_store.h"
#include "fit/lbfgs.h"
#include "kernels/srbf_kernels.h"
#include "model/model_file.h"

namespace btf {

struct FitOptions {
    ModelShape shape;              // J = 20, K = 3, optimal by default (the thesis's)
    uint32_t finest_level = 0;     // the store level the model starts at
    int coarsest_level = -1;       // -1: the 1x1 level
    double c_mip = 1e-5;           // weight of the mipmap term
    // Weight of the smoothness term. 0 by measurement (docs/MEASUREMENTS.md, "the regularisation
    // weights"): with the viewer's exact filtering (ModelFilter::texels, its default) the term buys
    // nothing a user sees; without it the texel RMS and the rendered error are both 2-13% lower on
    // every dataset measured. Parameter filtering (--filter parameters, the thesis's) needs
    // coherent neighbours: fit with 1e-4 for it (its error between texels then within 1.2x of the
    // texel RMS on the synthetic presets, at +12-14% texel RMS).
    double c_smooth = 0;
    int iterations = 20;           // L-BFGS steps per texel and level on all samples, below the coarsest level
    // L-BFGS steps at the coarsest level (every finer texel descends from its texels; usually the
    // single 1x1 texel, so they cost seconds, not minutes). The default by measurement
    // (docs/MEASUREMENTS.md): the 100 steps of before left the root far from converged, and every
    // level below inherited that (level-0 RMS 5% higher on a real material, 45% on a synthetic
    // one); the solver stops earlier where it converges (usually after 1500-3000 steps).
    int coarsest_iterations = 3000;
    // Optimal reparameterization only: the coarsest level's first angle_warmup steps keep the mode
    // angles at their start (the halfway set), the rest move them too. -1 (the default) tries 0,
    // coarsest_iterations / 2 and coarsest_iterations (the coarsest level fitted as halfway, the
    // finer ones free): each is fitted from the coarsest level down to the probe level (the first
    // level with at least kProbeTexels texels, not finer than finest_level), and every texel of those
    // levels keeps the candidate with its lowest E_b; the finer levels descend from the chosen
    // texels. Why: where the angles move from the first step, the coarsest fit lands in a different
    // basin than with them held first, and which serves the finer levels better depends on the
    // material and the region. One warm-up for the whole fit, chosen by the 4x4 level's RMS, picked
    // the worse one on 3 of 11 study datasets (docs/MEASUREMENTS.md, "the angle warm-up per
    // texel"); the third candidate keeps halfway's own coarse fit within reach (on a uniform measured
    // BRDF the free angles ended 17% above it). The probes cost three fits of the coarse levels
    // (whose result is kept, not fitted again) and are deterministic, so a resumed or sharded fit
    // that runs them again chooses the same.
    int angle_warmup = -1;
    // Optimal reparameterization only: the halfway guard. Optimal contains halfway as a special case,
    // so after each tile's fit every texel is compared with its halfway candidate (its lobes with the
    // angles at the halfway set and the amplitudes solved for them: one projection and one evaluation
    // per tile) and replaced by it where that fits its data better. LevelReport::halfway_texels counts them.
    bool halfway_guard = true;
    static constexpr std::size_t kProbeTexels = 64;
    // Solve the amplitudes by least squares inside the objective (texel_objectives.h), so that
    // L-BFGS moves only the nonlinear parameters. The default by measurement (docs/MEASUREMENTS.md):
    // with the angles' steepness 0.25 (srbf_layout.h) it gives the lowest RMS of every variant tried,
    // 10-20% below plain L-BFGS, at ~2.7x the time per iteration.
    bool variable_projection = true;
    int em_iterations = 0;         // EM steps of the coarsest level's start (em_start.h); 0: the spread alone.
                                   // Measured on corduroy 8x8 (J = 8, 60 iterations), level-0 RMS: 0 steps
                                   // 0.0450, 5 steps 0.0459, 30 steps 0.0507 (better coarsest RMS, worse basins).
    LbfgsOptions lbfgs;            // tolerances etc.; max_iterations is set from `iterations`
    ObjectiveLayout layout = ObjectiveLayout::automatic;
    std::vector<float> weights;    // per sample (empty: all 1); 0 leaves a sample out (it costs nothing)
    // Below the coarsest level, every texel first takes subsample_iterations L-BFGS steps on a fixed
    // random subsample_fraction of the samples (cost in proportion), then `iterations` on all.
    // The defaults by measurement (docs/MEASUREMENTS.md, real corduroy 32x32 at full resolution):
    // 60 + 20 reach the level-0 RMS of 40 full iterations 1.5% lower in the same time, and within 1%
    // of 100 full iterations in a third of their time.
    int subsample_iterations = 60;
    double subsample_fraction = 0.125;
    // A fraction of the (weighted) samples held out of the fit, on which each level's RMS is
    // measured too (LevelReport::holdout_rms); 0: none.
    double holdout = 0;
    // Good enough: a texel whose objective (E_b / (3 S_w) plus the mipmap and smoothness terms)
    // falls to target_rms^2 stops, at its start or after any step, at every level; 0: never.
    double target_rms = 0;
    // Lobes whose RMS contribution stays below prune_rms at every texel of every level are left out
    // of the model (fewer planes, a cheaper renderer); 0: keep all. The default is a tenth of the
    // quantisation noise of 8-bit data (1/255/sqrt(12) = 1.1e-3): invisible.
    double prune_rms = 1e-4;
    // Where the fit records every finished tile (fit_checkpoint.h; empty: nowhere). With resume, a
    // checkpoint there of the same fit is continued; without, one there is an error.
    std::filesystem::path checkpoint;
    bool resume = false;
    // One shard of one level of a tile-sharded fit (btf-shard): only the tiles t of `level` with
    // t % count == index are fitted, every coarser level is read, complete, from `checkpoint` (an
    // error when one is not), and the shard's tiles are recorded in the checkpoint folder `records`
    // (resumed when it holds some already: a shard that died continues). Nothing finer is fitted and
    // no model is made. A tile's fit depends only on the coarser levels and its own starting values,
    // so the shards merged (merge_shard_records) and finished by fit_store with `resume` give the
    // unsharded fit's model bit for bit.
    struct ShardTask {
        uint32_t level = 0, index = 0, count = 1;
        std::filesystem::path records;
    };
    std::optional<ShardTask> shard;
    void validate(const LevelStore& store) const;
};

struct FitProgress {
    uint32_t level = 0, levels_total = 0, level_index = 0;  // level: the store level; index: 0 = first fitted
    uint32_t tile = 0, tiles = 0;
    int round = 0;
    std::size_t active = 0, texels = 0;
    double seconds = 0;  // since the fit started
    double rms = 0;      // sqrt of the tile's mean objective now
    double done = 0;     // share of the fit's texels (all levels) finished, 0..1
    double eta = -1;     // seconds left, from this run's pace below the coarsest level (eta_seconds; -1: not known yet)
};

// Seconds left at the pace of `seconds` spent on `texels` texels, with `remaining` to go; -1 until
// kEtaMinTexels texels below the coarsest level give a pace that means something (the coarsest
// level's thousands of iterations per texel do not: they are not counted).
inline constexpr std::size_t kEtaMinTexels = 64;
double eta_seconds(double seconds, std::size_t texels, std::size_t remaining);
// Called after every round of every tile; stop ends the fit early keeping what is done, abort
// throws btf::Cancelled.
using FitCallback = std::function<CallbackReturn(const FitProgress&)>;

// Where a level's fitting time went, wall seconds over the tiles fitted in this run (tiles read back
// from a checkpoint count nothing): each kind of device call, waited for, and the host's own work.
struct FitStages {
    double uploads = 0;           // directions and tile data to the device (set_samples, set_data)
    double objective = 0;         // objective + gradient dispatches (SrbfObjectiveKernel::evaluate)
    double gram = 0;              // the amplitudes' normal equations (variable projection), on the device
    double amplitude_solves = 0;  // their J x J solves, on the host
    double other = 0;             // the rest: L-BFGS steps and line searches, the mipmap and smoothness
                                  // terms, the first phase's sample compaction, the halfway guard's choices
    double total() const { return uploads + objective + gram + amplitude_solves + other; }
    FitStages& operator+=(const FitStages& more) {
        uploads += more.uploads, objective += more.objective, gram += more.gram;
        amplitude_solves += more.amplitude_solves, other += more.other;
        return *this;
    }
};

struct LevelReport {
    uint32_t level = 0, width = 0, height = 0;
    double rms = 0;         // sqrt(E_b / (3 S_w texels)) on the training samples
    double holdout_rms = 0; // the same on the held-out samples (0 without FitOptions::holdout)
    double seconds = 0;
    std::size_t evaluations = 0;
    std::array<std::size_t, kTerminationKinds> terminations{};
    double mean_iterations = 0;
    std::size_t halfway_texels = 0;  // texels the halfway guard replaced (FitOptions::halfway_guard)
    FitStages stages;
    // The convergence curve: after each round of L-BFGS evaluations, sqrt of the mean over the
    // level's texels of the objective (E_b normalised, plus the mipmap and smoothness terms; a
    // texel that has stopped keeps its final value).
    std::vector<double> curve;
};

struct FitResult {
    ModelFile model;                   // levels finest first (empty for a shard: FitOptions::shard)
    std::vector<LevelReport> levels;   // in fitting order (coarsest first)
    double seconds = 0;
    std::size_t resumed_tiles = 0;     // tiles read back from the checkpoint instead of fitted
    std::vector<uint32_t> pruned_lobes;  // lobes left out of the model (FitOptions::prune_rms)
    double pruned_rms_bound = 0;       // no texel's RMS grew by more than this through pruning
    int chosen_angle_warmup = -1;      // what FitOptions::angle_warmup = -1 chose in this run (-1: nothing chosen)
};

// Everything that changes a fit's result (the checkpoint's fingerprint).
nlohmann::json fit_fingerprint(const vk::Context& ctx, const LevelStore& store, const FitOptions& options);

FitResult fit_store(const vk::Context& ctx, const LevelStore& store, const FitOptions& options,
                    const FitCallback& callback = {});

class DeviceVarProObjective;
// The halfway guard (FitOptions::halfway_guard) on one batch of texels: `points` (problems x P, an
// optimal shape's fitted parameters) and `values` (their E_b from `data_term`, the objective whose
// samples and data are set). Each texel's candidate keeps its lobes' centres and bandwidths, puts the
// angles at the halfway set and takes the amplitudes `projection` solves for them; where the
// candidate's E_b is lower, it replaces the texel's point and value. Returns how many it replaced.
uint32_t guard_halfway(const ModelShape& shape, BatchObjective& data_term, DeviceVarProObjective& projection,
                       std::span<const uint32_t> problems, std::span<double> points, std::span<double> values);

}  // namespace btf
