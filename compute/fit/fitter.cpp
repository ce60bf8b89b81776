#include "fit/fitter.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>

#include <xxhash.h>

#include "base/error.h"
#include "fit/em_start.h"
#include "fit/fit_checkpoint.h"
#include "fit/sample_subset.h"
#include "fit/texel_objectives.h"
#include "base/version.h"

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

namespace {

// FitOptions::angle_warmup = -1: the coarsest levels fitted with each candidate warm-up down to the
// probe level, in a copy of the fit that records nothing; the warm-up with the lower RMS there.
int choose_angle_warmup(const vk::Context& ctx, const LevelStore& store, const FitOptions& options, std::size_t coarsest,
                        const FitCallback& callback) {
    std::vector<int> candidates{0};
    for (const int warmup : {options.coarsest_iterations / 2, options.coarsest_iterations})
        if (warmup != candidates.back()) candidates.push_back(warmup);
    if (candidates.size() == 1) return 0;
    std::size_t probe = coarsest;
    while (probe > options.finest_level && store.level_size(probe).texel_count() < FitOptions::kProbeTexels) --probe;
    FitOptions head = options;
    head.finest_level = uint32_t(probe);
    head.checkpoint.clear();
    head.resume = false;
    head.shard.reset();
    head.prune_rms = 0;
    // The caller's callback sees the probes as work on the coarsest level (it may cancel them).
    FitCallback forward;
    if (callback)
        forward = [&](const FitProgress& p) {
            FitProgress q = p;
            q.level = uint32_t(coarsest), q.level_index = 0, q.levels_total = uint32_t(coarsest - options.finest_level + 1);
            q.tile = 0, q.tiles = 1, q.done = 0, q.eta = -1;
            return callback(q);
        };
    int choice = candidates[0];
    double best = std::numeric_limits<double>::infinity();
    for (const int warmup : candidates) {
        head.angle_warmup = warmup;
        const FitResult r = fit_store(ctx, store, head, forward);
        if (r.levels.empty()) break;  // stopped before a level was done: keep the first candidate
        if (r.levels.back().rms < best) best = r.levels.back().rms, choice = warmup;
    }
    return choice;
}

}  // namespace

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

FitResult fit_store(const vk::Context& ctx, const LevelStore& store, const FitOptions& options, const FitCallback& callback) {
    options.validate(store);
    const auto start = Clock::now();
    const ModelShape& shape = options.shape;
    const std::size_t P = shape.param_count(), S = store.sample_count();
    const std::size_t coarsest = options.coarsest_level < 0 ? store.level_count() - 1 : std::size_t(options.coarsest_level);
    // The samples fitted (weight > 0, not held out), the cheap first phase's random share of them,
    // and the held-out ones (FitOptions::holdout).
    const auto [training, holdout] =
        split_holdout(store.sample_lights(), store.sample_views(), options.weights, options.holdout, kHoldoutSeed);
    require(training.weight_sum > 0, "the sample weights sum to 0: nothing to fit");
    const SampleSubset first_phase = weighted_samples(store.sample_lights(), store.sample_views(), options.weights,
                                                      random_samples(training, options.subsample_fraction, kSubsampleSeed));
    // The training samples as weights over all of them, for the coarsest level's start.
    std::vector<float> training_weights(S, 0.0f);
    for (std::size_t k = 0; k < training.size(); ++k) training_weights[training.index[k]] = training.weights.empty() ? 1.0f : training.weights[k];
    const SampleDirections start_samples{store.sample_lights(), store.sample_views(), training_weights};

    SrbfObjectiveKernel kernel(ctx, shape, store.precision(), options.layout);
    DeviceTexelObjective device(kernel);
    DeviceVarProObjective varpro(kernel);
    BatchObjective& data_term = options.variable_projection ? static_cast<BatchObjective&>(varpro) : device;
    // Puts a subset's directions and a tile's data of those samples on the device; returns the
    // objective's normalisation 1 / (3 S_w).
    std::vector<std::byte> compacted;
    auto use_samples = [&](const SampleSubset& set, std::size_t level, const TileRect& tile) {
        kernel.set_samples(set.directions());
        const std::span<const std::byte> raw(store.texel_data(level, tile.first_texel),
                                             tile.texel_count() * store.values_per_texel() * bytes_per_value(store.precision()));
        if (set.all) {
            kernel.set_data(raw, tile.texel_count());
        } else {
            compacted = set.compact(raw, tile.texel_count(), S, bytes_per_value(store.precision()));
            kernel.set_data(compacted, tile.texel_count());
        }
        return 1.0 / (3.0 * set.weight_sum);
    };
    LbfgsOptions lbfgs = options.lbfgs;
    lbfgs.free_parameters = options.variable_projection ? varpro_free_mask(shape) : free_parameter_mask(shape);
    if (options.target_rms > 0) lbfgs.value_target = options.target_rms * options.target_rms;

    std::optional<FitCheckpoint> checkpoint, shard_records;
    const nlohmann::json fingerprint = fit_fingerprint(ctx, store, options);
    if (!options.checkpoint.empty()) checkpoint.emplace(options.checkpoint, fingerprint, options.resume || options.shard);
    if (options.shard) shard_records.emplace(options.shard->records, fingerprint, true);

    FitResult result;
    std::vector<std::vector<double>> fitted(store.level_count());  // per level, final, row-major texels x P
    // The parameters of texel (x, y)'s parent at level + 1 (eq. 3.13: (x/2, y/2), clamped for odd
    // sizes): where a texel starts and what the mipmap term compares it with.
    auto parent_of = [&](std::size_t level, uint32_t x, uint32_t y) {
        const LevelSize parent_size = store.level_size(level + 1);
        const TexelXY parent{std::min(x / 2, parent_size.width - 1), std::min(y / 2, parent_size.height - 1)};
        return &fitted[level + 1][param_offset(parent_size, parent, P)];
    };
    bool stopped = false;
    // The coarsest level's angle warm-up (FitOptions::angle_warmup), chosen when that level is first
    // fitted (never for a fit that reads it back from its checkpoint).
    std::optional<int> chosen_warmup;
    auto coarsest_warmup = [&]() {
        if (!shape.fits_angles()) return 0;
        if (options.angle_warmup >= 0) return options.angle_warmup;
        if (!chosen_warmup) chosen_warmup = choose_angle_warmup(ctx, store, options, coarsest, callback);
        return *chosen_warmup;
    };
    // Progress by texels (finer levels dominate the work): all of them, finished ones (also those
    // read back from the checkpoint). The ETA's pace: seconds per texel of this run's tiles below the
    // coarsest level, whose long fit (thousands of iterations for a texel or two) says nothing of
    // theirs: its pace once put "5h25m" on a 90-second fit.
    std::size_t texels_total = 0, texels_done = 0, pace_texels = 0;
    double pace_seconds = 0;
    for (std::size_t level = options.shard ? options.shard->level : options.finest_level; level <= coarsest; ++level) {
        if (options.shard && level == options.shard->level) {  // the shard's own tiles of its level
            for (uint32_t t = options.shard->index; t < store.tiles_x(level) * store.tiles_y(level); t += options.shard->count)
                texels_total += store.tile(level, t % store.tiles_x(level), t / store.tiles_x(level)).texel_count();
        } else {
            texels_total += store.level_size(level).texel_count();
        }
    }
    for (std::size_t level = coarsest + 1; level-- > options.finest_level && !stopped;) {
        const LevelSize size = store.level_size(level);
        std::vector<double> params(size.texel_count() * P);
        if (level == coarsest) {
            // Every texel of the coarsest level (usually one) from its own EM start.
            std::vector<float> data(store.values_per_texel());
            for (uint32_t y = 0; y < size.height; ++y)
                for (uint32_t x = 0; x < size.width; ++x) {
                    store.read_texel(level, x, y, data);
                    const auto start_params = em_start(shape, start_samples, data, options.em_iterations);
                    std::copy(start_params.begin(), start_params.end(), &params[param_offset(size, {x, y}, P)]);
                }
        } else {
            for (uint32_t y = 0; y < size.height; ++y)
                for (uint32_t x = 0; x < size.width; ++x)
                    std::copy_n(parent_of(level, x, y), P, &params[param_offset(size, {x, y}, P)]);
        }
        const std::vector<double> previous_sweep = params;  // the smoothness term's neighbours
        LevelReport report;
        report.level = uint32_t(level), report.width = size.width, report.height = size.height;
        const uint32_t tiles = store.tiles_x(level) * store.tiles_y(level);
        const bool shard_level = options.shard && options.shard->level == level;
        // The tiles recorded already, by index: the fit's own (a resumed fit, or the coarser levels of
        // a shard, which must be complete), or the shard's.
        std::vector<TileRecord> recorded = shard_level ? shard_records->load(uint32_t(level), P)
                                           : checkpoint              ? checkpoint->load(uint32_t(level), P)
                                                                     : std::vector<TileRecord>{};
        std::vector<const TileRecord*> resumed(tiles, nullptr);
        for (const TileRecord& r : recorded) {
            require(r.tile < tiles, (shard_level ? shard_records : checkpoint)->dir().string(), ": level ", level, " has no tile ", r.tile);
            resumed[r.tile] = &r;
            ++result.resumed_tiles;
        }
        if (options.shard && level > options.shard->level)
            require(recorded.size() == tiles, checkpoint->dir().string(), ": level ", level, " has ", recorded.size(), " of its ", tiles,
                    " tiles: merge its shards before fitting level ", options.shard->level);
        double sse = 0, holdout_sse = 0;
        std::size_t iteration_sum = 0;
        std::vector<double> curve_sum;  // the level's objective summed over its texels, per round
        // One path for a tile just fitted and one read back from the checkpoint, so that a resumed
        // fit adds up exactly as an uninterrupted one.
        auto take = [&](const TileRect& tile, const TileRecord& r) {
            for (std::size_t i = 0; i < tile.texel_count(); ++i)
                std::copy_n(&r.params[i * P], P, &params[param_offset(size, tile_texel(tile, i), P)]);
            sse += r.sse;
            holdout_sse += r.holdout_sse;
            iteration_sum += r.iteration_sum;
            report.evaluations += r.evaluations;
            report.halfway_texels += r.halfway_texels;
            for (std::size_t k = 0; k < kTerminationKinds; ++k) report.terminations[k] += r.terminations[k];
            if (r.curve.size() > curve_sum.size()) curve_sum.resize(r.curve.size(), curve_sum.empty() ? 0.0 : curve_sum.back());
            for (std::size_t k = 0; k < curve_sum.size(); ++k)
                curve_sum[k] += r.curve.empty() ? 0.0 : r.curve[std::min(k, r.curve.size() - 1)];
            report.seconds += r.seconds;
            texels_done += tile.texel_count();
        };
        for (uint32_t ty = 0, tile_index = 0; ty < store.tiles_y(level) && !stopped; ++ty)
            for (uint32_t tx = 0; tx < store.tiles_x(level) && !stopped; ++tx, ++tile_index) {
                const TileRect tile = store.tile(level, tx, ty);
                if (shard_level && tile_index % options.shard->count != options.shard->index) continue;  // another shard's
                if (const TileRecord* r = resumed[tile_index]) {
                    require(r->params.size() == tile.texel_count() * P, "the checkpoint's level ", level, " tile ", tile_index,
                            " holds the wrong number of texels");
                    take(tile, *r);
                    continue;
                }
                const auto tile_start = Clock::now();
                const std::size_t n = tile.texel_count();
                TileObjective objective(data_term, n, options.c_mip, options.c_smooth);
                objective.has_parent = level != coarsest;
                std::vector<double> points(n * P);
                std::vector<uint32_t> problems(n);
                for (std::size_t i = 0; i < n; ++i) {
                    problems[i] = uint32_t(i);
                    const auto [x, y] = tile_texel(tile, i);
                    std::copy_n(&params[param_offset(size, {x, y}, P)], P, &points[i * P]);
                    if (objective.has_parent) std::copy_n(parent_of(level, x, y), P, &objective.parent[i * P]);
                    for (int dy = -2; dy <= 2; ++dy)
                        for (int dx = -2; dx <= 2; ++dx) {
                            const int nx = int(x) + dx, ny = int(y) + dy;
                            if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= int(size.width) || ny >= int(size.height)) continue;
                            const double* v = &previous_sweep[param_offset(size, {uint32_t(nx), uint32_t(ny)}, P)];
                            for (std::size_t k = 0; k < P; ++k) {
                                objective.neighbour_sum[i * P + k] += v[k];
                                objective.neighbour_sq[i] += v[k] * v[k];
                            }
                            ++objective.neighbour_count[i];
                        }
                }
                TileRecord record;
                record.tile = tile_index;
                auto on_round = [&](const BatchIterationSummary& it) {
                    record.curve.push_back(it.value_sum);
                    if (!callback) return CallbackReturn::proceed;
                    FitProgress progress;
                    progress.level = uint32_t(level);
                    progress.levels_total = uint32_t(coarsest - options.finest_level + 1);
                    progress.level_index = uint32_t(coarsest - level);
                    progress.tile = tile_index, progress.tiles = tiles;
                    progress.round = int(record.curve.size()), progress.active = it.active, progress.texels = n;
                    progress.seconds = std::chrono::duration<double>(Clock::now() - start).count();
                    progress.rms = std::sqrt(std::max(0.0, it.value_sum) / double(n));
                    progress.done = double(texels_done) / double(texels_total);
                    progress.eta = eta_seconds(pace_seconds, pace_texels, texels_total - texels_done);
                    return callback(progress);
                };
                // First phase: a random share of the samples, cheap steps towards the basin; then
                // all of them (a fresh curvature history, since the objective changed).
                const int first_iterations = level == coarsest ? 0 : options.subsample_iterations;
                BatchSummary summary;
                auto run_phase = [&](int iterations) {
                    lbfgs.max_iterations = iterations;
                    summary = minimize_batch(objective, problems, points, lbfgs, on_round);
                    if (summary.counts[std::size_t(Termination::aborted)]) throw Cancelled();
                    record.evaluations += summary.evaluations;
                    for (std::size_t i = 0; i < n; ++i) record.iteration_sum += uint64_t(summary.iterations[i]);
                    stopped = summary.counts[std::size_t(Termination::stopped)] > 0;
                };
                if (first_iterations > 0) {
                    objective.norm = use_samples(first_phase, level, tile);
                    run_phase(first_iterations);
                }
                objective.norm = use_samples(training, level, tile);
                if (level == coarsest) {
                    const int warmup = std::min(coarsest_warmup(), options.coarsest_iterations);
                    if (warmup > 0 && !stopped) {  // the angles held at their start first
                        const std::vector<uint8_t> free = lbfgs.free_parameters;
                        for (uint32_t k = 0; k < shape.modes; ++k) lbfgs.free_parameters[k] = 0;
                        run_phase(warmup);
                        lbfgs.free_parameters = free;
                    }
                    if (!stopped && options.coarsest_iterations > warmup) run_phase(options.coarsest_iterations - warmup);
                } else if (!stopped) {
                    run_phase(options.iterations);
                }
                if (options.variable_projection) varpro.project(problems, points);  // the amplitudes that go with them
                for (std::size_t k = 0; k < kTerminationKinds; ++k) record.terminations[k] = summary.counts[k];
                // E_b alone at the final parameters, for the level's RMS.
                std::vector<double> values(n);
                std::vector<double> gradients(n * P);
                device.evaluate(problems, points, values, gradients);
                if (options.halfway_guard && shape.fits_angles() && !stopped)
                    record.halfway_texels = guard_halfway(shape, device, varpro, problems, points, values);
                record.sse = std::accumulate(values.begin(), values.end(), 0.0);
                if (holdout.size() > 0) {  // and on the held-out samples
                    use_samples(holdout, level, tile);
                    device.evaluate(problems, points, values, gradients);
                    record.holdout_sse = std::accumulate(values.begin(), values.end(), 0.0);
                }
                record.params = std::move(points);
                record.seconds = std::chrono::duration<double>(Clock::now() - tile_start).count();
                // A stopped tile is kept in the model but not recorded: a resumed fit fits it again.
                if (shard_level && !stopped) shard_records->append(uint32_t(level), record, P);
                else if (checkpoint && !stopped) checkpoint->append(uint32_t(level), record, P);
                take(tile, record);
                if (level != coarsest) pace_seconds += record.seconds, pace_texels += n;
            }
        if (shard_level) {  // the shard's tiles are recorded; the level is whole once its shards are merged
            result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
            return result;
        }
        report.rms = std::sqrt(sse / (3.0 * training.weight_sum) / double(size.texel_count()));
        if (holdout.size() > 0) report.holdout_rms = std::sqrt(holdout_sse / (3.0 * holdout.weight_sum) / double(size.texel_count()));
        report.mean_iterations = double(iteration_sum) / double(size.texel_count());
        for (double v : curve_sum) report.curve.push_back(std::sqrt(std::max(0.0, v) / double(size.texel_count())));
        result.levels.push_back(report);
        fitted[level] = std::move(params);
    }

    // The model: every fitted level, finest first.
    // A fit stopped early has only the coarser levels: the model starts at the finest one reached.
    std::size_t finest_fitted = options.finest_level;
    while (fitted[finest_fitted].empty()) ++finest_fitted;
    // Lobe pruning: a lobe's RMS contribution at a texel is sqrt(|F_j|^2 A_jj / (3 S_w)) with A the
    // amplitudes' Gram matrix on the training samples (one Gram dispatch per tile). A lobe below
    // prune_rms at every texel of every level is dropped from the model (the largest one always
    // stays); by the triangle inequality no texel's RMS grows by more than the sum of the dropped
    // lobes' peaks, which the result reports.
    std::vector<uint32_t> kept(shape.lobes);
    std::iota(kept.begin(), kept.end(), 0u);
    if (options.prune_rms > 0 && !stopped) {
        std::vector<double> peak(shape.lobes, 0.0);
        const std::size_t G = kernel.gram_size();
        std::vector<float> gram, tile_params;
        for (std::size_t level = finest_fitted; level <= coarsest; ++level) {
            const LevelSize size = store.level_size(level);
            for (uint32_t ty = 0; ty < store.tiles_y(level); ++ty)
                for (uint32_t tx = 0; tx < store.tiles_x(level); ++tx) {
                    const TileRect tile = store.tile(level, tx, ty);
                    const std::size_t n = tile.texel_count();
                    const double norm = use_samples(training, level, tile);
                    std::vector<uint32_t> problems(n);
                    tile_params.resize(n * P);
                    for (std::size_t i = 0; i < n; ++i) {
                        problems[i] = uint32_t(i);
                        const double* p = &fitted[level][param_offset(size, tile_texel(tile, i), P)];
                        for (std::size_t k = 0; k < P; ++k) tile_params[i * P + k] = float(p[k]);
                    }
                    gram.resize(n * G);
                    kernel.gram(problems, tile_params, gram);
                    for (std::size_t i = 0; i < n; ++i) {
                        const double* texel = &fitted[level][param_offset(size, tile_texel(tile, i), P)];
                        for (uint32_t j = 0; j < shape.lobes; ++j) {
                            const double* F = texel + shape.lobe_offset(j);
                            const double energy = (F[0] * F[0] + F[1] * F[1] + F[2] * F[2]) *
                                                  double(gram[i * G + std::size_t{j} * (j + 1) / 2 + j]);
                            peak[j] = std::max(peak[j], std::sqrt(std::max(0.0, energy * norm)));
                        }
                    }
                }
        }
        const uint32_t largest = uint32_t(std::max_element(peak.begin(), peak.end()) - peak.begin());
        kept.clear();
        for (uint32_t j = 0; j < shape.lobes; ++j) {
            if (peak[j] >= options.prune_rms || j == largest) {
                kept.push_back(j);
            } else {
                result.pruned_lobes.push_back(j);
                result.pruned_rms_bound += peak[j];
            }
        }
    }
    ModelShape model_shape = shape;
    model_shape.lobes = uint32_t(kept.size());

    ModelFile& m = result.model;
    m.shape = model_shape;
    m.first_level = uint32_t(finest_fitted);
    m.source_name = store.dataset_name();
    m.source_key = store.key();
    m.software = software_version();
    m.fit = {{"c_mip", options.c_mip}, {"c_smooth", options.c_smooth}, {"iterations", options.iterations},
             {"coarsest_iterations", options.coarsest_iterations}, {"angle_warmup", options.angle_warmup},
             {"coarsest_level", coarsest}, {"device", ctx.describe()}, {"variable_projection", options.variable_projection},
             {"subsample_iterations", options.subsample_iterations}, {"subsample_fraction", options.subsample_fraction},
             {"holdout", options.holdout}, {"halfway_guard", options.halfway_guard}, {"target_rms", options.target_rms}, {"training_samples", training.size()},
             {"lobes_fitted", shape.lobes}, {"prune_rms", options.prune_rms}, {"pruned_lobes", result.pruned_lobes},
             {"pruned_rms_bound", result.pruned_rms_bound}};
    for (std::size_t level = finest_fitted; level <= coarsest; ++level) {
        ModelLevel ml;
        const LevelSize size = store.level_size(level);
        ml.width = size.width, ml.height = size.height;
        ml.planes = kept.size() == shape.lobes
                        ? params_to_planes(shape, fitted[level], size.texel_count())
                        : params_to_planes(model_shape, select_lobes(shape, fitted[level], size.texel_count(), kept),
                                           size.texel_count());
        for (const LevelReport& r : result.levels)
            if (r.level == level) ml.rms = r.rms;
        m.levels.push_back(std::move(ml));
    }
    result.chosen_angle_warmup = chosen_warmup.value_or(-1);
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return result;
}

}  // namespace btf
