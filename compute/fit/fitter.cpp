#include "fit/fitter.h"

#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <tuple>

#include <xxhash.h>

#include "base/error.h"
#include "base/version.h"
#include "fit/em_start.h"
#include "fit/fit_checkpoint.h"
#include "fit/sample_subset.h"
#include "fit/texel_objectives.h"

namespace btf {
namespace {

using Clock = std::chrono::steady_clock;
constexpr uint64_t kHoldoutSeed = 0x686f6c646f7574, kSubsampleSeed = 0x73756273616d70;

// A tile's objective: the device's E_b, normalised, plus the mipmap and smoothness terms.
class TileObjective final : public BatchObjective {
public:
    TileObjective(BatchObjective& base, std::size_t texels, double c_mip, double c_smooth)
        : base_(&base), P_(base.parameter_count()), c_mip_(c_mip), c_smooth_(c_smooth) {
        parent.assign(texels * P_, 0.0);
        neighbour_sum.assign(texels * P_, 0.0);
        neighbour_sq.assign(texels, 0.0);
        neighbour_count.assign(texels, 0);
    }
    std::size_t parameter_count() const override { return P_; }
    void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                  std::span<double> gradients) override {
        base_->evaluate(problems, points, values, gradients);
        for (std::size_t i = 0; i < problems.size(); ++i) {
            const std::size_t t = problems[i];
            const double* x = &points[i * P_];
            double* g = &gradients[i * P_];
            const double* p = &parent[t * P_];
            const double* ns = &neighbour_sum[t * P_];
            const double n = neighbour_count[t];
            double mip = 0, xx = 0, xs = 0;
            for (std::size_t k = 0; k < P_; ++k) {
                const double d = x[k] - p[k];
                mip += d * d, xx += x[k] * x[k], xs += x[k] * ns[k];
                g[k] = g[k] * norm + (has_parent ? 2 * c_mip_ * d : 0.0) + 2 * c_smooth_ * (n * x[k] - ns[k]);
            }
            values[i] = values[i] * norm + (has_parent ? c_mip_ * mip : 0.0) + c_smooth_ * (n * xx - 2 * xs + neighbour_sq[t]);
        }
    }

    double norm = 1;  // of E_b: 1 / (3 S_w) of the samples on the device
    bool has_parent = false;
    std::vector<double> parent, neighbour_sum, neighbour_sq;
    std::vector<uint32_t> neighbour_count;

private:
    BatchObjective* base_;
    std::size_t P_;
    double c_mip_, c_smooth_;
};

// Texel i of a tile (row-major inside it) in the level's grid.
struct TexelXY {
    uint32_t x, y;
};
TexelXY tile_texel(const TileRect& tile, std::size_t i) {
    return {tile.x0 + uint32_t(i % tile.width), tile.y0 + uint32_t(i / tile.width)};
}
// Where texel (x, y)'s P parameters start in a level's row-major array.
std::size_t param_offset(const LevelSize& size, TexelXY t, std::size_t P) { return (std::size_t{t.y} * size.width + t.x) * P; }

}  // namespace

double eta_seconds(double seconds, std::size_t texels, std::size_t remaining) {
    if (texels < kEtaMinTexels || !(seconds >= 0)) return -1;
    return seconds * double(remaining) / double(texels);
}

void FitOptions::validate(const LevelStore& store) const {
    shape.validate();
    require(store.channels() == 3, "the fitter needs RGB data, the store has ", store.channels(), " channels");
    require(finest_level < store.level_count(), "finest level ", finest_level, " does not exist (the store has levels 0..",
            store.level_count() - 1, ")");
    const std::size_t coarsest = coarsest_level < 0 ? store.level_count() - 1 : std::size_t(coarsest_level);
    require(coarsest < store.level_count() && coarsest >= finest_level, "coarsest level ", coarsest_level,
            " must lie between the finest level ", finest_level, " and ", store.level_count() - 1);
    require(c_mip >= 0 && c_smooth >= 0 && std::isfinite(c_mip) && std::isfinite(c_smooth),
            "c_mip and c_smooth must be finite and non-negative");
    require(iterations >= 1, "iterations must be positive, got ", iterations);
    require(coarsest_iterations >= 1, "coarsest iterations must be positive, got ", coarsest_iterations);
    require(angle_warmup >= -1, "the angle warm-up must be -1 (choose) or a number of steps, got ", angle_warmup);
    require(subsample_iterations >= 0, "subsample iterations must not be negative, got ", subsample_iterations);
    require(subsample_fraction > 0 && subsample_fraction <= 1, "the subsample fraction must lie in (0, 1], got ", subsample_fraction);
    require(holdout >= 0 && holdout < 1, "the held-out fraction must lie in [0, 1), got ", holdout);
    require(prune_rms >= 0 && std::isfinite(prune_rms), "the pruning threshold must be finite and non-negative, got ", prune_rms);
    require(target_rms >= 0 && std::isfinite(target_rms), "the target RMS must be finite and non-negative, got ", target_rms);
    require(weights.empty() || weights.size() == store.sample_count(), weights.size(), " weights for ",
            store.sample_count(), " samples");
    if (shard) {
        require(shard->count >= 1 && shard->index < shard->count, "shard ", shard->index, " of ", shard->count, " does not exist");
        require(shard->level >= finest_level && shard->level <= coarsest, "shard level ", shard->level, " is not fitted (levels ",
                finest_level, "..", coarsest, ")");
        require(!checkpoint.empty() && !shard->records.empty(), "a shard needs the fit's checkpoint and a folder for its records");
    }
}

nlohmann::json fit_fingerprint(const vk::Context& ctx, const LevelStore& store, const FitOptions& options) {
    const LbfgsOptions& l = options.lbfgs;
    return {{"store", store.key()},
            {"device", ctx.describe()},
            {"shape", options.shape.describe()},
            {"finest_level", options.finest_level},
            {"coarsest_level", options.coarsest_level},
            {"c_mip", options.c_mip},
            {"c_smooth", options.c_smooth},
            {"iterations", options.iterations},
            {"coarsest_iterations", options.coarsest_iterations},
            {"angle_warmup", options.angle_warmup},
            // -1 chooses per texel of the probe levels (since 2026-12-25; before: one warm-up for the
            // whole fit), so an older checkpoint of such a fit does not resume into this one.
            {"angle_warmup_choice", cat("per texel, probe ", FitOptions::kProbeTexels)},
            {"variable_projection", options.variable_projection},
            {"halfway_guard", options.halfway_guard},
            {"em_iterations", options.em_iterations},
            {"subsample_iterations", options.subsample_iterations},
            {"subsample_fraction", options.subsample_fraction},
            {"holdout", options.holdout},
            {"target_rms", options.target_rms},
            {"prune_rms", options.prune_rms},
            {"layout", int(options.layout)},
            {"lbfgs", {l.memory, l.max_line_search_steps, l.gradient_tolerance, l.function_tolerance, l.c1, l.c2}},
            {"weights", options.weights.empty() ? std::string("all 1")
                                                : cat(std::hex, XXH3_64bits(options.weights.data(), options.weights.size() * sizeof(float)))}};
}

uint32_t guard_halfway(const ModelShape& shape, BatchObjective& data_term, DeviceVarProObjective& projection,
                       std::span<const uint32_t> problems, std::span<double> points, std::span<double> values) {
    const std::size_t P = shape.param_count(), n = problems.size();
    std::vector<double> candidate(points.begin(), points.end());
    for (std::size_t i = 0; i < n; ++i)
        for (uint32_t k = 0; k < shape.modes; ++k) candidate[i * P + k] = u_of_alpha(start_alpha(Reparam::halfway, k));
    projection.project(problems, candidate);
    std::vector<double> candidate_values(n), gradients(n * P);
    data_term.evaluate(problems, candidate, candidate_values, gradients);
    uint32_t replaced = 0;
    for (std::size_t i = 0; i < n; ++i)
        if (candidate_values[i] < values[i]) {
            std::copy_n(&candidate[i * P], P, &points[i * P]);
            values[i] = candidate_values[i];
            ++replaced;
        }
    return replaced;
}

namespace {

// One run of fit_store, carved into its steps: the level loop (run), a level (fit_level), a tile
// (fit_tile: its objective gathered, its two phases of L-BFGS), lobe pruning (prune) and the model's
// assembly (assemble_model). The kernels' contract holds: a subset's directions and a tile's data go
// to the device once per phase (use_samples).
class StoreFit {
public:
    StoreFit(const vk::Context& ctx, const LevelStore& store, const FitOptions& options, const FitCallback& callback)
        : ctx_(ctx),
          store_(store),
          options_(options),
          callback_(callback),
          start_(Clock::now()),
          shape_(options.shape),
          P_(shape_.param_count()),
          S_(store.sample_count()),
          coarsest_(options.coarsest_level < 0 ? store.level_count() - 1 : std::size_t(options.coarsest_level)),
          kernel_(ctx, shape_, store.precision(), options.layout),
          // Under variable projection E_b's own evaluations need values only (the final RMS, the guard).
          device_(kernel_, options.variable_projection ? Amplitudes::held : Amplitudes::differentiated),
          varpro_(kernel_),
          fitted_(store.level_count()),
          prefit_(store.level_count()),
          prefit_complete_(store.level_count(), false),
          prefit_stages_(store.level_count()) {
        // The samples fitted (weight > 0, not held out), the cheap first phase's random share of
        // them, and the held-out ones (FitOptions::holdout).
        std::tie(training_, holdout_) =
            split_holdout(store.sample_lights(), store.sample_views(), options.weights, options.holdout, kHoldoutSeed);
        require(training_.weight_sum > 0, "the sample weights sum to 0: nothing to fit");
        first_phase_ = weighted_samples(store.sample_lights(), store.sample_views(), options.weights,
                                        random_samples(training_, options.subsample_fraction, kSubsampleSeed));
        // The training samples as weights over all of them, for the coarsest level's start.
        training_weights_.assign(S_, 0.0f);
        for (std::size_t k = 0; k < training_.size(); ++k)
            training_weights_[training_.index[k]] = training_.weights.empty() ? 1.0f : training_.weights[k];
        lbfgs_ = options.lbfgs;
        lbfgs_.free_parameters = options.variable_projection ? varpro_free_mask(shape_) : free_parameter_mask(shape_);
        if (options.target_rms > 0) lbfgs_.value_target = options.target_rms * options.target_rms;
        const nlohmann::json fingerprint = fit_fingerprint(ctx, store, options);
        if (!options.checkpoint.empty()) checkpoint_.emplace(options.checkpoint, fingerprint, options.resume || options.shard);
        if (options.shard) shard_records_.emplace(options.shard->records, fingerprint, true);
        texels_total_ = texels_to_fit();
    }

    // Coarse to fine, then pruning and the model; a shard's run ends after its level.
    FitResult run() {
        if (probe_needed()) probe_warmups();
        // Levels the probes chose are taken even where a stop came during them.
        for (std::size_t level = coarsest_ + 1; level-- > options_.finest_level && (!stopped_ || !prefit_[level].empty());)
            if (!fit_level(level)) return finish();
        // A fit stopped early has only the coarser levels: the model starts at the finest one reached.
        std::size_t finest_fitted = options_.finest_level;
        while (fitted_[finest_fitted].empty()) ++finest_fitted;
        assemble_model(finest_fitted, options_.prune_rms > 0 && !stopped_ ? prune(finest_fitted) : all_lobes());
        result_.chosen_angle_warmup = chosen_warmup_;
        return finish();
    }

private:
    // What a level adds up over its tiles, fitted or read back, in one path so that a resumed fit adds
    // up exactly as an uninterrupted one.
    struct LevelTotals {
        LevelReport report;
        double sse = 0, holdout_sse = 0;
        std::size_t iteration_sum = 0;
        std::vector<double> curve_sum;  // the level's objective summed over its texels, per round
    };

    FitResult finish() {
        result_.seconds = std::chrono::duration<double>(Clock::now() - start_).count();
        return std::move(result_);
    }

    // Progress by texels (finer levels dominate the work): all of them, counting a shard's own tiles
    // of its level only.
    std::size_t texels_to_fit() const {
        std::size_t total = 0;
        for (std::size_t level = options_.shard ? options_.shard->level : options_.finest_level; level <= coarsest_; ++level) {
            if (options_.shard && level == options_.shard->level) {  // the shard's own tiles of its level
                for (uint32_t t = options_.shard->index; t < store_.tiles_x(level) * store_.tiles_y(level); t += options_.shard->count)
                    total += store_.tile(level, t % store_.tiles_x(level), t / store_.tiles_x(level)).texel_count();
            } else {
                total += store_.level_size(level).texel_count();
            }
        }
        return total;
    }

    // The device calls' seconds so far (FitStages without `other`), to difference around a tile.
    FitStages device_call_seconds() const {
        const SrbfObjectiveKernel::CallSeconds& k = kernel_.call_seconds();
        return {k.uploads, k.objective, k.gram, varpro_.solve_seconds(), 0};
    }
    // A tile of `seconds` between the snapshots `before` and `after` into the level's stages.
    static void add_stages(FitStages& stages, const FitStages& before, const FitStages& after, double seconds) {
        const FitStages spent{after.uploads - before.uploads, after.objective - before.objective, after.gram - before.gram,
                              after.amplitude_solves - before.amplitude_solves, 0};
        stages += spent;
        stages.other += std::max(0.0, seconds - spent.total());
    }

    // Puts a subset's directions and a tile's data of those samples on the device; returns the
    // objective's normalisation 1 / (3 S_w).
    double use_samples(const SampleSubset& set, std::size_t level, const TileRect& tile) {
        kernel_.set_samples(set.directions());
        const std::span<const std::byte> raw(store_.texel_data(level, tile.first_texel),
                                             tile.texel_count() * store_.values_per_texel() * bytes_per_value(store_.precision()));
        if (set.all) {
            kernel_.set_data(raw, tile.texel_count());
        } else {
            compacted_ = set.compact(raw, tile.texel_count(), S_, bytes_per_value(store_.precision()));
            kernel_.set_data(compacted_, tile.texel_count());
        }
        return 1.0 / (3.0 * set.weight_sum);
    }

    // The parameters of texel (x, y)'s parent at level + 1 (eq. 3.13: (x/2, y/2), clamped for odd
    // sizes): where a texel starts and what the mipmap term compares it with.
    const double* parent_of(std::size_t level, uint32_t x, uint32_t y) const {
        const LevelSize parent_size = store_.level_size(level + 1);
        const TexelXY parent{std::min(x / 2, parent_size.width - 1), std::min(y / 2, parent_size.height - 1)};
        return &fitted_[level + 1][param_offset(parent_size, parent, P_)];
    }

    // The coarsest level's angle warm-up (FitOptions::angle_warmup): given, or the candidate the
    // probes are fitting now; fixed angles have none.
    int coarsest_warmup() const {
        if (!shape_.fits_angles()) return 0;
        return options_.angle_warmup >= 0 ? options_.angle_warmup : probe_warmup_;
    }

    // FitOptions::angle_warmup = -1: the warm-ups the probes try (free at once, held for half the
    // coarsest steps, held for all of them) and the probe levels, coarsest_ down to the first level
    // with kProbeTexels texels (not finer than finest_level).
    std::vector<int> warmup_candidates() const {
        std::vector<int> candidates{0};
        for (const int warmup : {options_.coarsest_iterations / 2, options_.coarsest_iterations})
            if (warmup != candidates.back()) candidates.push_back(warmup);
        return candidates;
    }
    std::size_t probe_level() const {
        std::size_t probe = coarsest_;
        while (probe > options_.finest_level && store_.level_size(probe).texel_count() < FitOptions::kProbeTexels) --probe;
        return probe;
    }

    // Whether the probes run: a warm-up to choose, and a probe level not yet read back whole (from the
    // checkpoint, or for a shard's own level from its records). They are deterministic, so a resumed
    // or sharded fit that runs them again chooses what the recorded levels hold.
    bool probe_needed() const {
        if (!shape_.fits_angles() || options_.angle_warmup >= 0 || warmup_candidates().size() < 2) return false;
        const std::size_t probe = probe_level();
        for (std::size_t level = coarsest_ + 1; level-- > probe;) {
            const bool shard_level = options_.shard && options_.shard->level == level;
            const std::optional<FitCheckpoint>& records = shard_level ? shard_records_ : checkpoint_;
            const std::size_t tiles = std::size_t{store_.tiles_x(level)} * store_.tiles_y(level);
            if (!records || records->load(uint32_t(level), P_).size() < tiles) return true;
        }
        return false;
    }

    // The probes: the levels from coarsest_ to the probe level fitted once per warm-up candidate,
    // each candidate's chain from its own parents (so each is that warm-up's fit exactly), then every
    // texel of those levels keeps the candidate whose fit has its lowest E_b (prefit_, which
    // fit_level records as if fitted). The finer levels descend from the chosen texels. Why per
    // texel: which basin serves the finer levels depends on the material and on the region (the
    // 1x1 or 4x4 RMS alone picked the worse warm-up for whole fits: docs/MEASUREMENTS.md), and
    // the per-texel minimum is no worse than any candidate's fit at every probe level.
    void probe_warmups() {
        const std::vector<int> candidates = warmup_candidates();
        const std::size_t probe = probe_level();
        // chains[c][level] : the tiles' records of candidate c, empty where it stopped before the level
        std::vector<std::vector<std::vector<TileRecord>>> chains(candidates.size(), std::vector<std::vector<TileRecord>>(coarsest_ + 1));
        std::vector<std::vector<bool>> complete(candidates.size(), std::vector<bool>(coarsest_ + 1, false));
        probing_ = true;
        for (std::size_t c = 0; c < candidates.size() && !stopped_; ++c) {
            probe_warmup_ = candidates[c];
            for (std::size_t level = coarsest_ + 1; level-- > probe && !stopped_;) {
                const std::vector<double> start = level_start(level);
                std::vector<double> params = start;
                const LevelSize size = store_.level_size(level);
                const uint32_t tiles = store_.tiles_x(level) * store_.tiles_y(level);
                for (uint32_t ty = 0, index = 0; ty < store_.tiles_y(level) && !stopped_; ++ty)
                    for (uint32_t tx = 0; tx < store_.tiles_x(level) && !stopped_; ++tx, ++index) {
                        const TileRect tile = store_.tile(level, tx, ty);
                        const FitStages before = device_call_seconds();
                        chains[c][level].push_back(fit_tile(level, tile, index, tiles, start, start));
                        if (prefit_stages_[level].size() <= index) prefit_stages_[level].resize(index + 1);
                        add_stages(prefit_stages_[level][index], before, device_call_seconds(), chains[c][level].back().seconds);
                        place(params, size, tile, chains[c][level].back());
                    }
                complete[c][level] = !stopped_;
                fitted_[level] = std::move(params);  // the next level's parents in this chain
            }
        }
        probing_ = false;
        // Per level, the candidates whose chain finished it; a stop before any finished the coarsest
        // level keeps the first candidate's stopped tile (kept in the model, not recorded).
        std::vector<std::size_t> kept_by(candidates.size(), 0);
        for (std::size_t level = coarsest_ + 1; level-- > probe;) {
            fitted_[level].clear();
            std::vector<std::size_t> finished;
            for (std::size_t c = 0; c < candidates.size(); ++c)
                if (complete[c][level]) finished.push_back(c);
            if (finished.empty()) {
                if (level == coarsest_ && !chains[0][level].empty()) prefit_[level] = chains[0][level];
                break;
            }
            prefit_complete_[level] = true;
            for (std::size_t t = 0; t < chains[finished[0]][level].size(); ++t) {
                // The tile's record: each texel's parameters and E_b from its best candidate; the work
                // (seconds, evaluations) of all of them; the rest (iterations, terminations, curve)
                // from the candidate most of its texels kept.
                std::vector<std::size_t> votes(candidates.size(), 0);
                TileRecord merged = chains[finished[0]][level][t];
                const std::size_t n = merged.texel_sse.size();
                for (std::size_t i = 0; i < n; ++i) {
                    std::size_t best = finished[0];
                    for (const std::size_t c : finished)
                        if (chains[c][level][t].texel_sse[i] < chains[best][level][t].texel_sse[i]) best = c;
                    const TileRecord& from = chains[best][level][t];
                    std::copy_n(&from.params[i * P_], P_, &merged.params[i * P_]);
                    merged.texel_sse[i] = from.texel_sse[i];
                    if (!from.texel_holdout_sse.empty()) merged.texel_holdout_sse[i] = from.texel_holdout_sse[i];
                    ++votes[best];
                    if (level == probe) ++kept_by[best];
                }
                const TileRecord& majority = chains[std::size_t(std::max_element(votes.begin(), votes.end()) - votes.begin())][level][t];
                merged.iteration_sum = majority.iteration_sum, merged.terminations = majority.terminations;
                merged.curve = majority.curve, merged.halfway_texels = majority.halfway_texels;
                merged.seconds = 0, merged.evaluations = 0;
                for (const std::size_t c : finished) merged.seconds += chains[c][level][t].seconds, merged.evaluations += chains[c][level][t].evaluations;
                merged.sse = std::accumulate(merged.texel_sse.begin(), merged.texel_sse.end(), 0.0);
                merged.holdout_sse = std::accumulate(merged.texel_holdout_sse.begin(), merged.texel_holdout_sse.end(), 0.0);
                prefit_[level].push_back(std::move(merged));
            }
        }
        if (std::accumulate(kept_by.begin(), kept_by.end(), std::size_t{0}) > 0)
            chosen_warmup_ = candidates[std::size_t(std::max_element(kept_by.begin(), kept_by.end()) - kept_by.begin())];
    }

    // Where a level's texels start: the coarsest level's (usually one) from their own EM starts, every
    // finer one from its parent.
    std::vector<double> level_start(std::size_t level) const {
        const LevelSize size = store_.level_size(level);
        std::vector<double> params(size.texel_count() * P_);
        if (level == coarsest_) {
            const SampleDirections start_samples{store_.sample_lights(), store_.sample_views(), training_weights_};
            std::vector<float> data(store_.values_per_texel());
            for (uint32_t y = 0; y < size.height; ++y)
                for (uint32_t x = 0; x < size.width; ++x) {
                    store_.read_texel(level, x, y, data);
                    const auto start_params = em_start(shape_, start_samples, data, options_.em_iterations);
                    std::copy(start_params.begin(), start_params.end(), &params[param_offset(size, {x, y}, P_)]);
                }
        } else {
            for (uint32_t y = 0; y < size.height; ++y)
                for (uint32_t x = 0; x < size.width; ++x) std::copy_n(parent_of(level, x, y), P_, &params[param_offset(size, {x, y}, P_)]);
        }
        return params;
    }

    // A tile's parameters into the level's row-major array.
    void place(std::vector<double>& params, const LevelSize& size, const TileRect& tile, const TileRecord& r) const {
        for (std::size_t i = 0; i < tile.texel_count(); ++i)
            std::copy_n(&r.params[i * P_], P_, &params[param_offset(size, tile_texel(tile, i), P_)]);
    }

    // A tile fitted or read back: its parameters into the level's, its numbers into the totals.
    void take(LevelTotals& totals, std::vector<double>& params, const LevelSize& size, const TileRect& tile, const TileRecord& r) {
        place(params, size, tile, r);
        totals.sse += r.sse;
        totals.holdout_sse += r.holdout_sse;
        totals.iteration_sum += r.iteration_sum;
        totals.report.evaluations += r.evaluations;
        totals.report.halfway_texels += r.halfway_texels;
        for (std::size_t k = 0; k < kTerminationKinds; ++k) totals.report.terminations[k] += r.terminations[k];
        std::vector<double>& curve = totals.curve_sum;
        if (r.curve.size() > curve.size()) curve.resize(r.curve.size(), curve.empty() ? 0.0 : curve.back());
        for (std::size_t k = 0; k < curve.size(); ++k) curve[k] += r.curve.empty() ? 0.0 : r.curve[std::min(k, r.curve.size() - 1)];
        totals.report.seconds += r.seconds;
        texels_done_ += tile.texel_count();
    }

    // One level, tile by tile, each fitted or read back from the checkpoint (or the shard's records);
    // false when it is a shard's level, whose tiles are recorded but not assembled.
    bool fit_level(std::size_t level) {
        const LevelSize size = store_.level_size(level);
        std::vector<double> params = level_start(level);
        const std::vector<double> previous_sweep = params;  // the smoothness term's neighbours
        LevelTotals totals;
        totals.report.level = uint32_t(level), totals.report.width = size.width, totals.report.height = size.height;
        const uint32_t tiles = store_.tiles_x(level) * store_.tiles_y(level);
        const bool shard_level = options_.shard && options_.shard->level == level;
        // The tiles recorded already, by index: the fit's own (a resumed fit, or the coarser levels of
        // a shard, which must be complete), or the shard's.
        std::vector<TileRecord> recorded = shard_level ? shard_records_->load(uint32_t(level), P_)
                                           : checkpoint_           ? checkpoint_->load(uint32_t(level), P_)
                                                                   : std::vector<TileRecord>{};
        std::vector<const TileRecord*> resumed(tiles, nullptr);
        for (const TileRecord& r : recorded) {
            require(r.tile < tiles, (shard_level ? shard_records_ : checkpoint_)->dir().string(), ": level ", level, " has no tile ", r.tile);
            resumed[r.tile] = &r;
            ++result_.resumed_tiles;
        }
        if (options_.shard && level > options_.shard->level)
            require(recorded.size() == tiles, checkpoint_->dir().string(), ": level ", level, " has ", recorded.size(), " of its ", tiles,
                    " tiles: merge its shards before fitting level ", options_.shard->level);
        // The probes' choice (probe_warmups) is taken and recorded as if fitted, even after a stop.
        const std::vector<TileRecord>& prefit = prefit_[level];
        uint32_t tile_index = 0;
        const auto go_on = [&] { return !stopped_ || tile_index < prefit.size(); };
        for (uint32_t ty = 0; ty < store_.tiles_y(level) && go_on(); ++ty)
            for (uint32_t tx = 0; tx < store_.tiles_x(level) && go_on(); ++tx, ++tile_index) {
                const TileRect tile = store_.tile(level, tx, ty);
                if (shard_level && tile_index % options_.shard->count != options_.shard->index) continue;  // another shard's
                if (const TileRecord* r = resumed[tile_index]) {
                    require(r->params.size() == tile.texel_count() * P_, "the checkpoint's level ", level, " tile ", tile_index,
                            " holds the wrong number of texels");
                    take(totals, params, size, tile, *r);
                    continue;
                }
                if (tile_index < prefit.size()) {
                    const TileRecord& record = prefit[tile_index];
                    totals.report.stages += prefit_stages_[level][tile_index];
                    // The pace of one candidate's fit, the work the finer levels' texels will take.
                    if (level != coarsest_) pace_seconds_ += record.seconds / double(warmup_candidates().size()), pace_texels_ += tile.texel_count();
                    if (prefit_complete_[level]) {
                        if (shard_level) shard_records_->append(uint32_t(level), record, P_);
                        else if (checkpoint_) checkpoint_->append(uint32_t(level), record, P_);
                    }
                    take(totals, params, size, tile, record);
                    continue;
                }
                const FitStages before = device_call_seconds();
                const TileRecord record = fit_tile(level, tile, tile_index, tiles, params, previous_sweep);
                add_stages(totals.report.stages, before, device_call_seconds(), record.seconds);
                // A stopped tile is kept in the model but not recorded: a resumed fit fits it again.
                if (shard_level && !stopped_) shard_records_->append(uint32_t(level), record, P_);
                else if (checkpoint_ && !stopped_) checkpoint_->append(uint32_t(level), record, P_);
                take(totals, params, size, tile, record);
                if (level != coarsest_) pace_seconds_ += record.seconds, pace_texels_ += tile.texel_count();
            }
        if (shard_level) return false;  // the level is whole once its shards are merged
        LevelReport& report = totals.report;
        report.rms = std::sqrt(totals.sse / (3.0 * training_.weight_sum) / double(size.texel_count()));
        if (holdout_.size() > 0)
            report.holdout_rms = std::sqrt(totals.holdout_sse / (3.0 * holdout_.weight_sum) / double(size.texel_count()));
        report.mean_iterations = double(totals.iteration_sum) / double(size.texel_count());
        for (double v : totals.curve_sum) report.curve.push_back(std::sqrt(std::max(0.0, v) / double(size.texel_count())));
        result_.levels.push_back(report);
        fitted_[level] = std::move(params);
        return true;
    }

    // The tile's objective: E_b plus the mipmap term against each texel's parent and the smoothness
    // term against its 5x5 neighbours of the level's start (previous_sweep).
    void gather_terms(std::size_t level, const TileRect& tile, const std::vector<double>& previous_sweep, TileObjective& objective) const {
        const LevelSize size = store_.level_size(level);
        for (std::size_t i = 0; i < tile.texel_count(); ++i) {
            const auto [x, y] = tile_texel(tile, i);
            if (objective.has_parent) std::copy_n(parent_of(level, x, y), P_, &objective.parent[i * P_]);
            for (int dy = -2; dy <= 2; ++dy)
                for (int dx = -2; dx <= 2; ++dx) {
                    const int nx = int(x) + dx, ny = int(y) + dy;
                    if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= int(size.width) || ny >= int(size.height)) continue;
                    const double* v = &previous_sweep[param_offset(size, {uint32_t(nx), uint32_t(ny)}, P_)];
                    for (std::size_t k = 0; k < P_; ++k) {
                        objective.neighbour_sum[i * P_ + k] += v[k];
                        objective.neighbour_sq[i] += v[k] * v[k];
                    }
                    ++objective.neighbour_count[i];
                }
        }
    }

    // Fits one tile from the level's parameters: a first phase on a random share of the samples
    // (cheap steps towards the basin; none at the coarsest level), then all of them with a fresh
    // curvature history (the coarsest level's angles held at their start for the warm-up first); the
    // halfway guard; E_b alone (and on the held-out samples) at the final parameters.
    TileRecord fit_tile(std::size_t level, const TileRect& tile, uint32_t tile_index, uint32_t tiles, const std::vector<double>& params,
                        const std::vector<double>& previous_sweep) {
        const auto tile_start = Clock::now();
        const LevelSize size = store_.level_size(level);
        const std::size_t n = tile.texel_count();
        BatchObjective& data_term = options_.variable_projection ? static_cast<BatchObjective&>(varpro_) : device_;
        TileObjective objective(data_term, n, options_.c_mip, options_.c_smooth);
        objective.has_parent = level != coarsest_;
        std::vector<double> points(n * P_);
        std::vector<uint32_t> problems(n);
        for (std::size_t i = 0; i < n; ++i) {
            problems[i] = uint32_t(i);
            std::copy_n(&params[param_offset(size, tile_texel(tile, i), P_)], P_, &points[i * P_]);
        }
        gather_terms(level, tile, previous_sweep, objective);
        TileRecord record;
        record.tile = tile_index;
        auto on_round = [&](const BatchIterationSummary& it) {
            record.curve.push_back(it.value_sum);
            if (!callback_) return CallbackReturn::proceed;
            FitProgress progress;
            progress.level = uint32_t(level);
            progress.levels_total = uint32_t(coarsest_ - options_.finest_level + 1);
            progress.level_index = uint32_t(coarsest_ - level);
            progress.tile = tile_index, progress.tiles = tiles;
            if (probing_) {  // the probes count as work on the coarsest level (FitOptions::angle_warmup)
                progress.level = uint32_t(coarsest_), progress.level_index = 0;
                progress.tile = 0, progress.tiles = 1;
            }
            progress.round = int(record.curve.size()), progress.active = it.active, progress.texels = n;
            progress.seconds = std::chrono::duration<double>(Clock::now() - start_).count();
            progress.rms = std::sqrt(std::max(0.0, it.value_sum) / double(n));
            progress.done = double(texels_done_) / double(texels_total_);
            progress.eta = eta_seconds(pace_seconds_, pace_texels_, texels_total_ - texels_done_);
            return callback_(progress);
        };
        BatchSummary summary;
        // Each phase goes on from the curvature the previous one built (on a share of the samples, or
        // with the angles held): the objectives are close enough that its pairs beat starting over.
        BatchCurvature curvature;
        auto run_phase = [&](int iterations) {
            lbfgs_.max_iterations = iterations;
            summary = minimize_batch(objective, problems, points, lbfgs_, on_round, &curvature);
            if (summary.counts[std::size_t(Termination::aborted)]) throw Cancelled();
            record.evaluations += summary.evaluations;
            for (std::size_t i = 0; i < n; ++i) record.iteration_sum += uint64_t(summary.iterations[i]);
            stopped_ = summary.counts[std::size_t(Termination::stopped)] > 0;
        };
        const int first_iterations = level == coarsest_ ? 0 : options_.subsample_iterations;
        if (first_iterations > 0) {
            objective.norm = use_samples(first_phase_, level, tile);
            run_phase(first_iterations);
        }
        objective.norm = use_samples(training_, level, tile);
        if (level == coarsest_) {
            const int warmup = std::min(coarsest_warmup(), options_.coarsest_iterations);
            if (warmup > 0 && !stopped_) {  // the angles held at their start first
                const std::vector<uint8_t> free = lbfgs_.free_parameters;
                for (uint32_t k = 0; k < shape_.modes; ++k) lbfgs_.free_parameters[k] = 0;
                run_phase(warmup);
                lbfgs_.free_parameters = free;
            }
            if (!stopped_ && options_.coarsest_iterations > warmup) run_phase(options_.coarsest_iterations - warmup);
        } else if (!stopped_) {
            run_phase(options_.iterations);
        }
        for (std::size_t k = 0; k < kTerminationKinds; ++k) record.terminations[k] = summary.counts[k];
        // E_b alone at the final parameters, for the level's RMS (with the amplitudes that go with them,
        // which the last round has mostly computed already).
        std::vector<double> values(n);
        std::vector<double> gradients(n * P_);
        if (options_.variable_projection) varpro_.project_and_evaluate(problems, points, values);
        else device_.evaluate(problems, points, values, gradients);
        if (options_.halfway_guard && shape_.fits_angles() && !stopped_)
            record.halfway_texels = guard_halfway(shape_, device_, varpro_, problems, points, values);
        record.sse = std::accumulate(values.begin(), values.end(), 0.0);
        record.texel_sse = values;
        if (holdout_.size() > 0) {  // and on the held-out samples
            use_samples(holdout_, level, tile);
            device_.evaluate(problems, points, values, gradients);
            record.holdout_sse = std::accumulate(values.begin(), values.end(), 0.0);
            record.texel_holdout_sse = std::move(values);
        }
        record.params = std::move(points);
        record.seconds = std::chrono::duration<double>(Clock::now() - tile_start).count();
        return record;
    }

    std::vector<uint32_t> all_lobes() const {
        std::vector<uint32_t> kept(shape_.lobes);
        std::iota(kept.begin(), kept.end(), 0u);
        return kept;
    }

    // Lobe pruning: a lobe's RMS contribution at a texel is sqrt(|F_j|^2 A_jj / (3 S_w)) with A the
    // amplitudes' Gram matrix on the training samples (one Gram dispatch per tile). A lobe below
    // prune_rms at every texel of every level is dropped from the model (the largest one always
    // stays); by the triangle inequality no texel's RMS grows by more than the sum of the dropped
    // lobes' peaks, which the result reports. Returns the lobes kept.
    std::vector<uint32_t> prune(std::size_t finest_fitted) {
        std::vector<double> peak(shape_.lobes, 0.0);
        const std::size_t G = kernel_.gram_size();
        std::vector<float> gram, tile_params;
        for (std::size_t level = finest_fitted; level <= coarsest_; ++level) {
            const LevelSize size = store_.level_size(level);
            for (uint32_t ty = 0; ty < store_.tiles_y(level); ++ty)
                for (uint32_t tx = 0; tx < store_.tiles_x(level); ++tx) {
                    const TileRect tile = store_.tile(level, tx, ty);
                    const std::size_t n = tile.texel_count();
                    const double norm = use_samples(training_, level, tile);
                    std::vector<uint32_t> problems(n);
                    tile_params.resize(n * P_);
                    for (std::size_t i = 0; i < n; ++i) {
                        problems[i] = uint32_t(i);
                        const double* p = &fitted_[level][param_offset(size, tile_texel(tile, i), P_)];
                        for (std::size_t k = 0; k < P_; ++k) tile_params[i * P_ + k] = float(p[k]);
                    }
                    gram.resize(n * G);
                    kernel_.gram(problems, tile_params, gram);
                    for (std::size_t i = 0; i < n; ++i) {
                        const double* texel = &fitted_[level][param_offset(size, tile_texel(tile, i), P_)];
                        for (uint32_t j = 0; j < shape_.lobes; ++j) {
                            const double* F = texel + shape_.lobe_offset(j);
                            const double energy =
                                (F[0] * F[0] + F[1] * F[1] + F[2] * F[2]) * double(gram[i * G + std::size_t{j} * (j + 1) / 2 + j]);
                            peak[j] = std::max(peak[j], std::sqrt(std::max(0.0, energy * norm)));
                        }
                    }
                }
        }
        const uint32_t largest = uint32_t(std::max_element(peak.begin(), peak.end()) - peak.begin());
        std::vector<uint32_t> kept;
        for (uint32_t j = 0; j < shape_.lobes; ++j) {
            if (peak[j] >= options_.prune_rms || j == largest) {
                kept.push_back(j);
            } else {
                result_.pruned_lobes.push_back(j);
                result_.pruned_rms_bound += peak[j];
            }
        }
        return kept;
    }

    // The model: every fitted level from finest_fitted, with the lobes kept, and the fit's record.
    void assemble_model(std::size_t finest_fitted, const std::vector<uint32_t>& kept) {
        ModelShape model_shape = shape_;
        model_shape.lobes = uint32_t(kept.size());
        ModelFile& m = result_.model;
        m.shape = model_shape;
        m.first_level = uint32_t(finest_fitted);
        m.source_name = store_.dataset_name();
        m.source_key = store_.key();
        m.software = software_version();
        m.fit = {{"c_mip", options_.c_mip}, {"c_smooth", options_.c_smooth}, {"iterations", options_.iterations},
                 {"coarsest_iterations", options_.coarsest_iterations}, {"angle_warmup", options_.angle_warmup},
                 {"coarsest_level", coarsest_}, {"device", ctx_.describe()}, {"variable_projection", options_.variable_projection},
                 {"subsample_iterations", options_.subsample_iterations}, {"subsample_fraction", options_.subsample_fraction},
                 {"holdout", options_.holdout}, {"halfway_guard", options_.halfway_guard}, {"target_rms", options_.target_rms},
                 {"training_samples", training_.size()}, {"lobes_fitted", shape_.lobes}, {"prune_rms", options_.prune_rms},
                 {"pruned_lobes", result_.pruned_lobes}, {"pruned_rms_bound", result_.pruned_rms_bound}};
        for (std::size_t level = finest_fitted; level <= coarsest_; ++level) {
            ModelLevel ml;
            const LevelSize size = store_.level_size(level);
            ml.width = size.width, ml.height = size.height;
            ml.planes = kept.size() == shape_.lobes
                            ? params_to_planes(shape_, fitted_[level], size.texel_count())
                            : params_to_planes(model_shape, select_lobes(shape_, fitted_[level], size.texel_count(), kept), size.texel_count());
            for (const LevelReport& r : result_.levels)
                if (r.level == level) ml.rms = r.rms;
            m.levels.push_back(std::move(ml));
        }
    }

    const vk::Context& ctx_;
    const LevelStore& store_;
    const FitOptions& options_;
    const FitCallback& callback_;
    const Clock::time_point start_;
    const ModelShape& shape_;
    const std::size_t P_, S_, coarsest_;
    SampleSubset training_, holdout_, first_phase_;
    std::vector<float> training_weights_;
    SrbfObjectiveKernel kernel_;
    DeviceTexelObjective device_;
    DeviceVarProObjective varpro_;
    std::vector<std::byte> compacted_;  // a subset's tile data, compacted (use_samples)
    LbfgsOptions lbfgs_;
    std::optional<FitCheckpoint> checkpoint_, shard_records_;
    FitResult result_;
    std::vector<std::vector<double>> fitted_;  // per level, final, row-major texels x P
    bool stopped_ = false;
    // The angle warm-up's probes (probe_warmups): the candidate being fitted, whether they run now,
    // per level the tiles they chose and whether those are whole (else kept but not recorded), and
    // the candidate most probe-level texels kept (-1: none chosen).
    int probe_warmup_ = 0;
    bool probing_ = false;
    std::vector<std::vector<TileRecord>> prefit_;
    std::vector<bool> prefit_complete_;
    std::vector<std::vector<FitStages>> prefit_stages_;  // per level and tile, of all the candidates
    int chosen_warmup_ = -1;
    // Progress: texels to fit and done (also those read back). The ETA's pace: seconds per texel of
    // this run's tiles below the coarsest level, whose long fit (thousands of iterations for a texel
    // or two) says nothing of theirs: its pace once put "5h25m" on a 90-second fit.
    std::size_t texels_total_ = 0, texels_done_ = 0, pace_texels_ = 0;
    double pace_seconds_ = 0;
};

}  // namespace

FitResult fit_store(const vk::Context& ctx, const LevelStore& store, const FitOptions& options, const FitCallback& callback) {
    options.validate(store);
    return StoreFit(ctx, store, options, callback).run();
}

}  // namespace btf
