// Batched L-BFGS on problems with known answers: Rosenbrock valleys, ill-conditioned quadratics,
// a domain whose outside is NaN, fixed parameters, the callback's stop and abort, and the
// recovery of a known SRBF model from data it generated (CPU twin, with and without variable
// projection, and the Vulkan kernel).
#include "fit/lbfgs.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "fit/texel_objectives.h"
#include "test_support.h"

namespace btf {
namespace {

// A BatchObjective from a per-problem function; counts what it was asked.
class Functions final : public BatchObjective {
public:
    using F = std::function<double(uint32_t problem, std::span<const double> x, std::span<double> g)>;
    Functions(std::size_t n, F f) : n_(n), f_(std::move(f)) {}
    std::size_t parameter_count() const override { return n_; }
    void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                  std::span<double> gradients) override {
        ++calls;
        batch_sizes.push_back(problems.size());
        for (std::size_t i = 0; i < problems.size(); ++i)
            values[i] = f_(problems[i], points.subspan(i * n_, n_), gradients.subspan(i * n_, n_));
    }
    int calls = 0;
    std::vector<std::size_t> batch_sizes;

private:
    std::size_t n_;
    F f_;
};

double rosenbrock(uint32_t, std::span<const double> x, std::span<double> g) {
    double f = 0;
    std::fill(g.begin(), g.end(), 0.0);
    for (std::size_t i = 0; i + 1 < x.size(); ++i) {
        const double a = x[i + 1] - x[i] * x[i], b = 1 - x[i];
        f += 100 * a * a + b * b;
        g[i] += -400 * a * x[i] - 2 * b;
        g[i + 1] += 200 * a;
    }
    return f;
}

std::vector<uint32_t> ids(std::size_t n) {
    std::vector<uint32_t> v(n);
    for (std::size_t i = 0; i < n; ++i) v[i] = uint32_t(i);
    return v;
}

TEST(BatchLbfgs, SolvesABatchOfRosenbrockValleysEachOnItsOwn) {
    for (std::size_t dim : {2u, 10u}) {
        const std::size_t n = 40;
        std::mt19937_64 rng(dim);
        // Anywhere in [-2, 2]^2 in 2-D; in 10-D within the global minimum's basin (the chained
        // Rosenbrock function has a second, local minimum near x0 = -1).
        std::uniform_real_distribution<double> u(dim == 2 ? -2.0 : 0.2, 2.0);
        std::vector<double> x(n * dim);
        for (double& v : x) v = u(rng);
        Functions f(dim, rosenbrock);
        LbfgsOptions o;
        o.max_iterations = 500;
        o.gradient_tolerance = 1e-10;
        o.function_tolerance = 0;
        const BatchSummary s = minimize_batch(f, ids(n), x, o);
        for (std::size_t i = 0; i < n; ++i) {
            EXPECT_EQ(s.termination[i], Termination::gradient_tolerance) << "dim " << dim << " problem " << i;
            for (std::size_t k = 0; k < dim; ++k) EXPECT_NEAR(x[i * dim + k], 1.0, 1e-5) << "dim " << dim << " problem " << i;
        }
        // One call per round, holding only the problems still running.
        EXPECT_EQ(f.calls, s.rounds);
        EXPECT_EQ(f.batch_sizes.front(), n);
        EXPECT_LT(f.batch_sizes.back(), n);
        EXPECT_TRUE(std::is_sorted(f.batch_sizes.rbegin(), f.batch_sizes.rend()));
        std::cout << "Rosenbrock " << dim << "-D: " << s.report() << "\n";
    }
}

TEST(BatchLbfgs, ABatchLargeEnoughForEveryCoreGivesWhatEachProblemGetsAlone) {
    // 200 problems: the updates between rounds run on several threads (chunks of 64); alone, a
    // problem is updated on the calling thread. Each problem's state is its own: bit-identical.
    const std::size_t dim = 6, n = 200;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> start(-1.5, 1.5);
    std::vector<double> together(n * dim);
    for (double& v : together) v = start(rng);
    std::vector<double> alone = together;
    Functions f(dim, rosenbrock);
    LbfgsOptions o;
    o.max_iterations = 300;
    BatchCurvature curvature;
    const BatchSummary batch = minimize_batch(f, ids(n), together, o, {}, &curvature);
    for (std::size_t i = 0; i < n; ++i) {
        const std::span<double> x(alone.data() + i * dim, dim);
        const BatchSummary one = minimize_batch(f, std::vector<uint32_t>{uint32_t(i)}, x, o);
        ASSERT_EQ(one.iterations[0], batch.iterations[i]) << "problem " << i;
        ASSERT_EQ(one.value[0], batch.value[i]) << "problem " << i;
        for (std::size_t k = 0; k < dim; ++k) ASSERT_EQ(x[k], together[i * dim + k]) << "problem " << i;
    }
    EXPECT_TRUE(curvature.fits(n, dim, o.memory));
}

// A quadratic of condition number 1e3 (x's i-th curvature grows as 10^(3i/(n-1))) around 0.5,
// its curvatures scaled by `scale` per problem p as (p + 1) * scale.
Functions::F scaled_quadratic(double scale) {
    return [scale](uint32_t p, std::span<const double> x, std::span<double> g) {
        double v = 0;
        for (std::size_t i = 0; i < x.size(); ++i) {
            const double c = std::pow(10.0, 3.0 * double(i) / double(x.size() - 1)) * (p + 1) * scale;
            v += c * (x[i] - 0.5) * (x[i] - 0.5);
            g[i] = 2 * c * (x[i] - 0.5);
        }
        return v;
    };
}

TEST(BatchLbfgs, IllConditionedQuadraticsReachTheirMinimum) {
    const std::size_t dim = 30;
    // Condition number 1e3 (at 1e6 L-BFGS needs thousands of iterations, here as in SciPy's).
    Functions f(dim, scaled_quadratic(1.0));
    std::vector<double> x(3 * dim, 1.0);
    LbfgsOptions o;
    o.max_iterations = 1000;
    o.gradient_tolerance = 1e-9;
    o.function_tolerance = 0;
    const BatchSummary s = minimize_batch(f, ids(3), x, o);
    for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_EQ(s.termination[i], Termination::gradient_tolerance);
        EXPECT_LT(s.value[i], 1e-12);
    }
}

TEST(BatchLbfgs, ALaterPhaseGoesOnFromTheCurvatureTheEarlierOneBuilt) {
    const std::size_t dim = 30, n = 3;
    // The fit's two phases in small: a few steps on a related objective (curvatures 10% off, as a
    // share of the samples gives), then the objective itself to convergence.
    Functions related(dim, scaled_quadratic(0.9)), exact(dim, scaled_quadratic(1.0));
    LbfgsOptions first, second;
    first.max_iterations = 12;
    second.max_iterations = 1000;
    second.gradient_tolerance = 1e-9;
    second.function_tolerance = 0;
    auto second_phase = [&](bool carry) {
        std::vector<double> x(n * dim, 1.0);
        BatchCurvature curvature;
        minimize_batch(related, ids(n), x, first, {}, carry ? &curvature : nullptr);
        if (carry) {
            EXPECT_TRUE(curvature.fits(n, dim, first.memory));
            for (int count : curvature.count) EXPECT_EQ(count, first.memory);  // 12 steps fill 8 slots
        }
        const BatchSummary s = minimize_batch(exact, ids(n), x, second, {}, carry ? &curvature : nullptr);
        for (std::size_t i = 0; i < n; ++i) {
            EXPECT_EQ(s.termination[i], Termination::gradient_tolerance);
            EXPECT_LT(s.value[i], 1e-12);
        }
        return s;
    };
    const BatchSummary fresh = second_phase(false), carried = second_phase(true);
    EXPECT_LT(carried.evaluations, fresh.evaluations) << "carried: " << carried.report() << "; fresh: " << fresh.report();

    // Pairs that do not fit the batch (another memory) are not used, and are replaced by the batch's.
    std::vector<double> x(n * dim, 1.0);
    BatchCurvature other;
    LbfgsOptions small = second;
    small.memory = 3;
    minimize_batch(related, ids(n), x, small, {}, &other);
    ASSERT_TRUE(other.fits(n, dim, 3));
    std::fill(x.begin(), x.end(), 1.0);
    const BatchSummary s = minimize_batch(exact, ids(n), x, second, {}, &other);
    EXPECT_EQ(s.counts[std::size_t(Termination::gradient_tolerance)], n) << s.report();
    EXPECT_TRUE(other.fits(n, dim, second.memory));
}

TEST(BatchLbfgs, AProblemAtItsTargetValueStopsThere) {
    Functions f(10, rosenbrock);
    std::vector<double> x(3 * 10, 0.5);
    for (std::size_t k = 0; k < 10; ++k) x[k] = 1.0;  // problem 0 starts at the minimum: one evaluation
    LbfgsOptions o;
    o.max_iterations = 500;
    o.value_target = 1e-3;
    const BatchSummary s = minimize_batch(f, ids(3), x, o);
    EXPECT_EQ(s.counts[std::size_t(Termination::target_reached)], 3u) << s.report();
    EXPECT_EQ(s.iterations[0], 0);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_LE(s.value[i], 1e-3);
    EXPECT_GT(s.value[1], 1e-8);  // stopped at "good enough", short of the minimum
    EXPECT_LT(s.iterations[1], 100);
    o.value_target = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THROW(minimize_batch(f, ids(3), x, o), Error);
}

TEST(BatchLbfgs, NonFiniteTrialPointsShrinkTheStepAndNeverPoisonAProblem) {
    // -log(1 - x^2) + 4 (x - 0.9)^2 lives on |x| < 1 and is NaN outside; its minimum, where
    // 2x / (1 - x^2) = 8 (0.9 - x), is at x = 0.63449.
    Functions f(1, [](uint32_t, std::span<const double> x, std::span<double> g) {
        const double v = x[0];
        g[0] = 2 * v / (1 - v * v) + 8 * (v - 0.9);
        return -std::log(1 - v * v) + 4 * (v - 0.9) * (v - 0.9);
    });
    std::vector<double> x{0.0, -0.5, 0.95};
    LbfgsOptions o;
    o.gradient_tolerance = 1e-10;
    const BatchSummary s = minimize_batch(f, ids(3), x, o);
    for (std::size_t i = 0; i < 3; ++i) {
        EXPECT_TRUE(s.termination[i] == Termination::gradient_tolerance || s.termination[i] == Termination::function_tolerance)
            << termination_name(s.termination[i]);
        EXPECT_TRUE(std::isfinite(x[i]));
        EXPECT_NEAR(x[i], 0.63449, 1e-4);
    }
    // A problem whose start is not finite ends alone.
    std::vector<double> y{0.0, 2.0};
    const BatchSummary t = minimize_batch(f, ids(2), y, o);
    EXPECT_EQ(t.termination[1], Termination::non_finite_start);
    EXPECT_NE(t.termination[0], Termination::non_finite_start);
    EXPECT_EQ(t.counts[std::size_t(Termination::non_finite_start)], 1u);
}

TEST(BatchLbfgs, FixedParametersKeepTheirStart) {
    Functions f(4, rosenbrock);
    std::vector<double> x{-1.2, 1.0, 0.3, 2.0};
    LbfgsOptions o;
    o.free_parameters = {1, 1, 0, 1};
    minimize_batch(f, ids(1), x, o);
    EXPECT_EQ(x[2], 0.3);
    EXPECT_NE(x[0], -1.2);
    LbfgsOptions bad;
    bad.free_parameters = {1, 1};
    EXPECT_NE(test::error_of([&] { minimize_batch(f, ids(1), x, bad); }).find("free_parameters holds 2 flags for 4"),
              std::string::npos);
}

TEST(BatchLbfgs, CallbackStopsWithTheBestPointsOrAbortsWithoutTouchingThem) {
    Functions f(2, rosenbrock);
    const std::vector<double> start{-1.2, 1.0, 2.0, -1.0};
    std::vector<double> x = start;
    int rounds = 0;
    const BatchSummary s = minimize_batch(f, ids(2), x, {}, [&](const BatchIterationSummary& it) {
        EXPECT_EQ(it.round, ++rounds);
        return it.round == 5 ? CallbackReturn::stop : CallbackReturn::proceed;
    });
    EXPECT_EQ(s.rounds, 5);
    EXPECT_EQ(s.counts[std::size_t(Termination::stopped)], 2u);
    std::vector<double> g(2);
    EXPECT_LT(rosenbrock(0, std::span(x).subspan(0, 2), g), rosenbrock(0, std::span(start).subspan(0, 2), g));
    std::vector<double> y = start;
    const BatchSummary a = minimize_batch(f, ids(2), y, {}, [](const BatchIterationSummary&) { return CallbackReturn::abort; });
    EXPECT_EQ(a.counts[std::size_t(Termination::aborted)], 2u);
    EXPECT_EQ(y, start);
}

// Data rendered in float from a known model, fitted from a start perturbed around the truth.
struct KnownModel {
    ModelShape shape{3, 2, Reparam::optimal};
    std::vector<Vec3> lights, views;
    std::vector<double> truth;
    std::vector<float> data;
    KnownModel() {
        std::mt19937_64 rng(3);
        std::uniform_real_distribution<double> u(0, 1);
        const DirectionSet bonn = DirectionSet::bonn81();
        for (std::size_t v = 0; v < 81; v += 4)
            for (std::size_t l = 0; l < 81; ++l) lights.push_back(bonn[l]), views.push_back(bonn[v]);
        SrbfTexel t;
        t.alpha = {0.6, 0.2};
        t.lobes.resize(3);
        for (uint32_t j = 0; j < 3; ++j) {
            t.lobes[j].amplitude = {0.2 + 0.2 * u(rng), 0.3 * u(rng), 0.1 + 0.3 * u(rng)};
            for (uint32_t k = 0; k < 2; ++k) {
                t.lobes[j].centre[k] = glm::normalize(Vec3(u(rng) - 0.5, u(rng) - 0.5, 1.0));
                t.lobes[j].bandwidth[k] = 2 + 10 * u(rng);
            }
        }
        truth = encode_params(shape, t);
        const auto values = srbf_reconstruct(shape, truth, {lights, views, {}});
        data.assign(values.begin(), values.end());
    }
    double relative_rms(std::span<const double> x) const {
        const auto fit = srbf_reconstruct(shape, x, {lights, views, {}});
        double e = 0, d = 0;
        for (std::size_t i = 0; i < fit.size(); ++i) e += (fit[i] - data[i]) * (fit[i] - data[i]), d += double(data[i]) * data[i];
        return std::sqrt(e / d);
    }
};

TEST(BatchLbfgs, RecoversAKnownSrbfModelOnTheCpuAndOnTheDevice) {
    const KnownModel m;
    std::mt19937_64 rng(8);
    std::normal_distribution<double> n(0, 0.05);
    std::vector<double> start = m.truth;
    for (double& v : start) v += n(rng);
    LbfgsOptions o;
    o.max_iterations = 2000;
    o.gradient_tolerance = 1e-12;
    o.function_tolerance = 1e-14;
    o.free_parameters = free_parameter_mask(m.shape);
    std::cout << "perturbed start: relative RMS " << m.relative_rms(start) << "\n";

    CpuTexelObjective cpu(m.shape, {m.lights, m.views, {}}, m.data);
    std::vector<double> x = start;
    const BatchSummary s = minimize_batch(cpu, ids(1), x, o);
    const double cpu_rms = m.relative_rms(x);
    std::cout << "CPU twin: relative RMS " << cpu_rms << " (" << s.report() << ", " << s.iterations[0] << " iterations)\n";
    EXPECT_LT(cpu_rms, 1e-4);

    // Variable projection reaches the same point in fewer iterations.
    VarProObjective varpro(cpu, m.shape, {m.lights, m.views, {}}, m.data);
    std::vector<double> z = start;
    LbfgsOptions ov = o;
    ov.free_parameters = varpro_free_mask(m.shape);
    const BatchSummary v = minimize_batch(varpro, ids(1), z, ov);
    varpro.project(ids(1), z);
    const double varpro_rms = m.relative_rms(z);
    std::cout << "variable projection: relative RMS " << varpro_rms << " (" << v.report() << ", " << v.iterations[0]
              << " iterations)\n";
    EXPECT_LT(varpro_rms, 1e-4);
    EXPECT_LT(v.iterations[0], s.iterations[0]);

    vk::ContextOptions co;
    co.validation = true;
    vk::Context ctx(co);
    SrbfObjectiveKernel kernel(ctx, m.shape, Precision::fp32);
    kernel.set_samples({m.lights, m.views, {}});
    kernel.set_data(std::as_bytes(std::span(m.data)), 1);
    DeviceTexelObjective device(kernel);
    std::vector<double> y = start;
    LbfgsOptions od = o;
    od.gradient_tolerance = 1e-6;  // float gradients: the noise floor is far above 1e-12
    od.function_tolerance = 1e-9;
    const BatchSummary t = minimize_batch(device, ids(1), y, od);
    const double device_rms = m.relative_rms(y);
    std::cout << "device: relative RMS " << device_rms << " (" << t.report() << ", " << t.iterations[0] << " iterations)\n";
    EXPECT_LT(device_rms, 1e-4);

    DeviceVarProObjective device_varpro(kernel);
    std::vector<double> w = start;
    LbfgsOptions odv = od;
    odv.free_parameters = varpro_free_mask(m.shape);
    const BatchSummary dv = minimize_batch(device_varpro, ids(1), w, odv);
    device_varpro.project(ids(1), w);
    const double device_varpro_rms = m.relative_rms(w);
    std::cout << "device, variable projection: relative RMS " << device_varpro_rms << " (" << dv.report() << ", "
              << dv.iterations[0] << " iterations)\n";
    EXPECT_LT(device_varpro_rms, 1e-4);
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

}  // namespace
}  // namespace btf
