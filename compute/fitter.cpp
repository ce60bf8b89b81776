#include "fitter.h"

#include <chrono>
#include <cmath>
#include <numeric>

#include <Eigen/Dense>

#include "error.h"
#include "em_start.h"
#include "texel_objectives.h"

namespace btf {
namespace {

using Clock = std::chrono::steady_clock;

// A tile's objective: the device's E_b, normalised, plus the mipmap and smoothness terms.
class TileObjective final : public BatchObjective {
public:
    TileObjective(BatchObjective& base, std::size_t texels, double norm, double c_mip, double c_smooth)
        : base_(&base), P_(base.parameter_count()), norm_(norm), c_mip_(c_mip), c_smooth_(c_smooth) {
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
                g[k] = g[k] * norm_ + (has_parent ? 2 * c_mip_ * d : 0.0) + 2 * c_smooth_ * (n * x[k] - ns[k]);
            }
            values[i] = values[i] * norm_ + (has_parent ? c_mip_ * mip : 0.0) + c_smooth_ * (n * xx - 2 * xs + neighbour_sq[t]);
        }
    }

    bool has_parent = false;
    std::vector<double> parent, neighbour_sum, neighbour_sq;
    std::vector<uint32_t> neighbour_count;

private:
    BatchObjective* base_;
    std::size_t P_;
    double norm_, c_mip_, c_smooth_;
};

}  // namespace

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
    require(weights.empty() || weights.size() == store.sample_count(), weights.size(), " weights for ",
            store.sample_count(), " samples");
}

FitResult fit_store(const vk::Context& ctx, const LevelStore& store, const FitOptions& options, const FitCallback& callback) {
    options.validate(store);
    const auto start = Clock::now();
    const ModelShape& shape = options.shape;
    const std::size_t P = shape.param_count(), S = store.sample_count();
    const std::size_t coarsest = options.coarsest_level < 0 ? store.level_count() - 1 : std::size_t(options.coarsest_level);
    const SampleDirections samples{store.sample_lights(), store.sample_views(), options.weights};
    const double weight_sum =
        options.weights.empty() ? double(S) : std::accumulate(options.weights.begin(), options.weights.end(), 0.0,
                                                              [](double a, float w) { return a + double(w); });
    require(weight_sum > 0, "the sample weights sum to 0: nothing to fit");
    const double norm = 1.0 / (3.0 * weight_sum);

    SrbfObjectiveKernel kernel(ctx, shape, store.precision(), options.layout);
    kernel.set_samples(samples);
    DeviceTexelObjective device(kernel);
    DeviceVarProObjective varpro(kernel);
    BatchObjective& data_term = options.variable_projection ? static_cast<BatchObjective&>(varpro) : device;
    LbfgsOptions lbfgs = options.lbfgs;
    lbfgs.free_parameters = options.variable_projection ? varpro_free_mask(shape) : free_parameter_mask(shape);

    FitResult result;
    std::vector<double> parent_params;  // the level above, final, row-major texels x P
    LevelSize parent_size{};
    // The parameters of texel (x, y)'s parent at the level above (eq. 3.13: (x/2, y/2), clamped
    // for odd sizes): where a texel starts and what the mipmap term compares it with.
    auto parent_of = [&](uint32_t x, uint32_t y) {
        const uint32_t px = std::min(x / 2, parent_size.width - 1), py = std::min(y / 2, parent_size.height - 1);
        return &parent_params[(std::size_t{py} * parent_size.width + px) * P];
    };
    std::vector<std::vector<double>> fitted(store.level_count());
    bool stopped = false;
    for (std::size_t level = coarsest + 1; level-- > options.finest_level && !stopped;) {
        const auto level_start = Clock::now();
        const LevelSize size = store.level_size(level);
        std::vector<double> params(size.texel_count() * P);
        if (level == coarsest) {
            // Every texel of the coarsest level (usually one) from its own EM start.
            std::vector<float> data(store.values_per_texel());
            for (uint32_t y = 0; y < size.height; ++y)
                for (uint32_t x = 0; x < size.width; ++x) {
                    store.read_texel(level, x, y, data);
                    const auto start_params = em_start(shape, samples, data, options.em_iterations);
                    std::copy(start_params.begin(), start_params.end(), &params[(std::size_t{y} * size.width + x) * P]);
                }
        } else {
            for (uint32_t y = 0; y < size.height; ++y)
                for (uint32_t x = 0; x < size.width; ++x)
                    std::copy_n(parent_of(x, y), P, &params[(std::size_t{y} * size.width + x) * P]);
        }
        const std::vector<double> previous_sweep = params;  // the smoothness term's neighbours
        LevelReport report;
        report.level = uint32_t(level), report.width = size.width, report.height = size.height;
        lbfgs.max_iterations = level == coarsest ? options.iterations * 5 : options.iterations;
        double sse = 0;
        const uint32_t tiles = store.tiles_x(level) * store.tiles_y(level);
        std::size_t iteration_sum = 0;
        for (uint32_t ty = 0, tile_index = 0; ty < store.tiles_y(level); ++ty)
            for (uint32_t tx = 0; tx < store.tiles_x(level); ++tx, ++tile_index) {
                const TileRect tile = store.tile(level, tx, ty);
                const std::size_t n = tile.texel_count();
                kernel.set_data(std::span(store.texel_data(level, tile.first_texel),
                                          n * store.values_per_texel() * bytes_per_value(store.precision())),
                                n);
                TileObjective objective(data_term, n, norm, options.c_mip, options.c_smooth);
                objective.has_parent = level != coarsest;
                std::vector<double> points(n * P);
                std::vector<uint32_t> problems(n);
                for (std::size_t i = 0; i < n; ++i) {
                    problems[i] = uint32_t(i);
                    const uint32_t x = tile.x0 + uint32_t(i % tile.width), y = tile.y0 + uint32_t(i / tile.width);
                    const std::size_t g = std::size_t{y} * size.width + x;
                    std::copy_n(&params[g * P], P, &points[i * P]);
                    if (objective.has_parent) std::copy_n(parent_of(x, y), P, &objective.parent[i * P]);
                    for (int dy = -2; dy <= 2; ++dy)
                        for (int dx = -2; dx <= 2; ++dx) {
                            const int nx = int(x) + dx, ny = int(y) + dy;
                            if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= int(size.width) || ny >= int(size.height)) continue;
                            const double* v = &previous_sweep[(std::size_t(ny) * size.width + std::size_t(nx)) * P];
                            for (std::size_t k = 0; k < P; ++k) {
                                objective.neighbour_sum[i * P + k] += v[k];
                                objective.neighbour_sq[i] += v[k] * v[k];
                            }
                            ++objective.neighbour_count[i];
                        }
                }
                const BatchSummary summary = minimize_batch(objective, problems, points, lbfgs, [&](const BatchIterationSummary& it) {
                    if (!callback) return CallbackReturn::proceed;
                    FitProgress progress;
                    progress.level = uint32_t(level);
                    progress.levels_total = uint32_t(coarsest - options.finest_level + 1);
                    progress.level_index = uint32_t(coarsest - level);
                    progress.tile = tile_index, progress.tiles = tiles;
                    progress.round = it.round, progress.active = it.active, progress.texels = n;
                    progress.seconds = std::chrono::duration<double>(Clock::now() - start).count();
                    return callback(progress);
                });
                if (summary.counts[std::size_t(Termination::aborted)]) throw Cancelled();
                if (options.variable_projection) varpro.project(problems, points);  // the amplitudes that go with them
                stopped = summary.counts[std::size_t(Termination::stopped)] > 0;
                for (std::size_t i = 0; i < n; ++i) {
                    const uint32_t x = tile.x0 + uint32_t(i % tile.width), y = tile.y0 + uint32_t(i / tile.width);
                    std::copy_n(&points[i * P], P, &params[(std::size_t{y} * size.width + x) * P]);
                    iteration_sum += std::size_t(summary.iterations[i]);
                }
                for (std::size_t k = 0; k < kTerminationKinds; ++k) report.terminations[k] += summary.counts[k];
                report.evaluations += summary.evaluations;
                // E_b alone at the final parameters, for the level's RMS.
                std::vector<double> values(n);
                std::vector<double> gradients(n * P);
                device.evaluate(problems, points, values, gradients);
                sse += std::accumulate(values.begin(), values.end(), 0.0);
                if (stopped) break;
            }
        report.rms = std::sqrt(sse * norm / double(size.texel_count()));
        report.mean_iterations = double(iteration_sum) / double(size.texel_count());
        report.seconds = std::chrono::duration<double>(Clock::now() - level_start).count();
        result.levels.push_back(report);
        fitted[level] = params;
        parent_params = std::move(params);
        parent_size = size;
    }

    // The model: every fitted level, finest first.
    // A fit stopped early has only the coarser levels: the model starts at the finest one reached.
    std::size_t finest_fitted = options.finest_level;
    while (fitted[finest_fitted].empty()) ++finest_fitted;
    ModelFile& m = result.model;
    m.shape = shape;
    m.first_level = uint32_t(finest_fitted);
    m.source_name = store.dataset_name();
    m.source_key = store.key();
    m.fit = {{"c_mip", options.c_mip}, {"c_smooth", options.c_smooth}, {"iterations", options.iterations},
             {"coarsest_level", coarsest}, {"device", ctx.describe()}};
    for (std::size_t level = finest_fitted; level <= coarsest; ++level) {
        ModelLevel ml;
        const LevelSize size = store.level_size(level);
        ml.width = size.width, ml.height = size.height;
        ml.planes = params_to_planes(shape, fitted[level], size.texel_count());
        for (const LevelReport& r : result.levels)
            if (r.level == level) ml.rms = r.rms;
        m.levels.push_back(std::move(ml));
    }
    result.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return result;
}

}  // namespace btf
