// The SRBF model's CPU evaluation: its maps and reparameterizations, the analytic gradient against
// Ceres' central differences and automatic differentiation (at random and at degenerate points),
// and a stress test that no parameter vector gives a NaN or Inf.
#include <cmath>
#include <random>

#include <ceres/dynamic_autodiff_cost_function.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "model/srbf_model.h"

namespace btf {
namespace {

struct Problem {
    ModelShape shape;
    std::vector<Vec3> lights, views;
    std::vector<float> weights;
    std::vector<float> data;
    SampleDirections samples() const { return {lights, views, weights}; }
};

Vec3 random_hemisphere(std::mt19937_64& rng, double max_theta_deg = 89.9) {
    std::uniform_real_distribution<double> u(0, 1);
    const double theta = max_theta_deg * u(rng), phi = 360.0 * u(rng);
    return direction_from_angles({theta, phi});
}

Problem random_problem(ModelShape shape, std::size_t samples, uint64_t seed, bool weighted = false) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    Problem p{shape, {}, {}, {}, {}};
    for (std::size_t s = 0; s < samples; ++s) {
        p.lights.push_back(random_hemisphere(rng));
        p.views.push_back(random_hemisphere(rng));
        if (weighted) p.weights.push_back(float(u(rng) < 0.2 ? 0.0 : u(rng) * 2));
        for (int c = 0; c < 3; ++c) p.data.push_back(float(u(rng)));
    }
    return p;
}

std::vector<double> random_params(const ModelShape& shape, std::mt19937_64& rng, double spread = 2.0) {
    std::normal_distribution<double> n(0, spread);
    std::vector<double> params = default_params(shape);
    for (double& x : params) x += n(rng) * 0.5;
    return params;
}

// E_b from the templated forward model, for Ceres' automatic differentiation: one residual, E
// itself, so the Jacobian row is the gradient.
struct ForwardFunctor {
    const Problem* p;
    template <class T>
    bool operator()(T const* const* params, T* residual) const {
        T e(0.0);
        for (std::size_t s = 0; s < p->lights.size(); ++s) {
            const double w = p->weights.empty() ? 1.0 : double(p->weights[s]);
            const auto rgb = srbf_predict(p->shape, params[0], p->lights[s], p->views[s]);
            for (std::size_t c = 0; c < 3; ++c) {
                const T r = T(double(p->data[3 * s + c])) - rgb[c];
                e += w * r * r;
            }
        }
        residual[0] = e;
        return true;
    }
};

std::vector<double> jacobian_row(ceres::DynamicCostFunction& f, std::size_t n, const std::vector<double>& x) {
    f.AddParameterBlock(int(n));
    f.SetNumResiduals(1);
    const double* blocks[] = {x.data()};
    std::vector<double> row(n);
    double* jacobians[] = {row.data()};
    double residual = 0;
    EXPECT_TRUE(f.Evaluate(blocks, &residual, jacobians));
    return row;
}

// Central differences are good to ~1e-6 of the gradient's norm here (truncation error against the
// exponentials' curvature); automatic differentiation checks the last digits.
constexpr double kCentralTolerance = 1e-4;

// Compares the analytic gradient with central differences (relative to the gradient's norm, since
// single entries may be ~0) and with automatic differentiation (exact up to rounding).
void check_gradient(const Problem& p, const std::vector<double>& x, double numeric_tolerance, const std::string& where) {
    const std::size_t n = p.shape.param_count();
    std::vector<double> analytic(n);
    const double e = srbf_objective(p.shape, x, p.samples(), p.data, analytic);
    ASSERT_TRUE(std::isfinite(e)) << where;
    double norm = 0;
    for (double g : analytic) {
        ASSERT_TRUE(std::isfinite(g)) << where;
        norm += g * g;
    }
    // Errors are relative to the gradient's norm, floored at the rounding noise of central
    // differences (~eps * E / step).
    norm = std::max(std::sqrt(norm), 1e-7 * (e + 1.0));

    ceres::DynamicAutoDiffCostFunction<ForwardFunctor, 8> autodiff(new ForwardFunctor{&p});
    const auto exact = jacobian_row(autodiff, n, x);
    // Central differences with an absolute step: every variable is an O(1) unconstrained number,
    // so a step relative to |x| (Ceres' numeric differentiation) would only lose digits near 0.
    std::vector<double> central(n), shifted = x;
    constexpr double h = 1e-5;
    for (std::size_t i = 0; i < n; ++i) {
        shifted[i] = x[i] + h;
        const double up = srbf_objective(p.shape, shifted, p.samples(), p.data, {});
        shifted[i] = x[i] - h;
        const double down = srbf_objective(p.shape, shifted, p.samples(), p.data, {});
        shifted[i] = x[i];
        central[i] = (up - down) / (2 * h);
    }
    double worst_exact = 0, worst_numeric = 0;
    std::size_t worst_at = 0;
    for (std::size_t i = 0; i < n; ++i) {
        worst_exact = std::max(worst_exact, std::abs(analytic[i] - exact[i]) / norm);
        const double d = std::abs(analytic[i] - central[i]) / norm;
        if (d > worst_numeric) worst_numeric = d, worst_at = i;
    }
    EXPECT_LT(worst_exact, 1e-10) << where << " (against automatic differentiation)";
    EXPECT_LT(worst_numeric, numeric_tolerance) << where << " (against central differences; worst parameter " << worst_at
                                                << ": analytic " << analytic[worst_at] << ", numeric " << central[worst_at] << ")";
}

TEST(SrbfModel, MapsStayInsideTheirBoundsAndRoundTrip) {
    for (double s : {-1e6, -30.0, -1.0, 0.0, 2.0, 30.0, 1e6}) {
        const double l = lambda_of(s);
        EXPECT_GE(l, SRBF_LAMBDA_MIN);
        EXPECT_LE(l, SRBF_LAMBDA_MAX * (1 + 1e-12));
        EXPECT_TRUE(std::isfinite(l));
        const double a = alpha_of(s);
        EXPECT_GE(a, SRBF_ALPHA_MIN);
        EXPECT_LE(a, SRBF_ALPHA_MAX);
    }
    for (double l : {0.02, 1.0, 37.5, 900.0}) EXPECT_NEAR(lambda_of(s_of_lambda(l)), l, 1e-9 * l);
    for (Reparam r : {Reparam::optimal, Reparam::halfway, Reparam::mirror})
        for (uint32_t k = 0; k < 4; ++k) EXPECT_NEAR(alpha_of(u_of_alpha(start_alpha(r, k))), start_alpha(r, k), 1e-12);
    // The singular angles (135 and -45 degrees) are out of reach.
    EXPECT_LT(SRBF_ALPHA_MAX, 135.0 * M_PI / 180 - 0.1);
    EXPECT_GT(SRBF_ALPHA_MIN, -45.0 * M_PI / 180 + 0.1);

    const ModelShape shape{5, 3, Reparam::optimal};
    const auto params = default_params(shape);
    ASSERT_EQ(params.size(), 3u + 5u * 15u);
    const SrbfTexel t = decode_params(shape, params);
    const auto again = encode_params(shape, t);
    for (std::size_t i = 0; i < params.size(); ++i) EXPECT_NEAR(again[i], params[i], 1e-9) << i;
    EXPECT_THROW(decode_params(shape, std::vector<double>(7)), Error);
    EXPECT_THROW((ModelShape{0, 3, Reparam::optimal}.validate()), Error);
    EXPECT_THROW((ModelShape{65, 3, Reparam::optimal}.validate()), Error);
    EXPECT_THROW((ModelShape{20, 5, Reparam::optimal}.validate()), Error);
    EXPECT_EQ(parse_reparam("halfway"), Reparam::halfway);
    EXPECT_FALSE(parse_reparam("half-way"));
}

TEST(SrbfModel, ReparameterizationsGiveTheDocumentedModeDirections) {
    const Vec3 wi = direction_from_angles({30, 10}), wo = direction_from_angles({60, 200});
    const Vec3 h = glm::normalize(wi + wo);
    const Vec3 expected_linear[4] = {h, wi, wo, glm::normalize(wi - 0.5 * wo)};
    for (Reparam r : {Reparam::halfway, Reparam::optimal}) {
        const ModelShape shape{1, 4, r};
        const auto params = default_params(shape);
        for (uint32_t k = 0; k < 4; ++k) {
            const auto psi = mode_direction(shape, params.data(), k, wi, wo);
            EXPECT_LT(glm::length(Vec3(psi[0], psi[1], psi[2]) - expected_linear[k]), 1e-6) << reparam_name(r) << " mode " << k;
        }
    }
    const ModelShape mirror{1, 4, Reparam::mirror};
    const auto params = default_params(mirror);
    const Vec3 expected_mirror[4] = {Vec3(-wi.x, -wi.y, wi.z), wi, wo, h};
    for (uint32_t k = 0; k < 4; ++k) {
        const auto psi = mode_direction(mirror, params.data(), k, wi, wo);
        EXPECT_LT(glm::length(Vec3(psi[0], psi[1], psi[2]) - expected_mirror[k]), 1e-6) << "mirror mode " << k;
    }
}

TEST(SrbfModel, PredictsAHandComputedLobe) {
    // One lobe, K = 2 halfway: F exp(l0 (h . xi0 - 1) + l1 (wi . xi1 - 1)).
    const ModelShape shape{1, 2, Reparam::halfway};
    SrbfTexel t;
    t.alpha = {start_alpha(Reparam::halfway, 0), start_alpha(Reparam::halfway, 1)};
    t.lobes.resize(1);
    t.lobes[0].amplitude = {0.5, 1.0, 2.0};
    t.lobes[0].centre[0] = {0, 0, 1};
    t.lobes[0].centre[1] = glm::normalize(Vec3(1, 0, 1));
    t.lobes[0].bandwidth = {10.0, 3.0};
    const auto params = encode_params(shape, t);
    const Vec3 wi = direction_from_angles({40, 0}), wo = direction_from_angles({20, 180});
    const Vec3 h = glm::normalize(wi + wo);
    const double g = std::exp(10.0 * (h.z - 1) + 3.0 * (glm::dot(wi, t.lobes[0].centre[1]) - 1));
    const auto rgb = srbf_predict(shape, params.data(), wi, wo);
    EXPECT_NEAR(rgb[0], 0.5 * g, 1e-6 * g);
    EXPECT_NEAR(rgb[2], 2.0 * g, 1e-6 * g);
    // And the objective is the squared error of that prediction.
    const std::vector<Vec3> lights{wi}, views{wo};
    const std::vector<float> data{0.25f, 0.5f, 1.0f};
    const double e = srbf_objective(shape, params, {lights, views, {}}, data, {});
    const double expected = std::pow(0.25 - rgb[0], 2) + std::pow(0.5 - rgb[1], 2) + std::pow(1.0 - rgb[2], 2);
    EXPECT_NEAR(e, expected, 1e-9);
}

TEST(SrbfModel, HalfwayBaselineIsNotTheCollapsedEveryModeHalfVector) {
    // With every mode the half vector, K lobes multiply into one: exp(sum_k l_k (h.xi_k - 1)) is a
    // single lobe in h. The halfway set (h, wi, wo) must not be that: its K = 3 value differs from
    // every K = 1 model's along directions where h is fixed and wi moves.
    const ModelShape k3{1, 3, Reparam::halfway};
    SrbfTexel t;
    for (uint32_t k = 0; k < 3; ++k) t.alpha[k] = start_alpha(Reparam::halfway, k);
    t.lobes.resize(1);
    t.lobes[0].amplitude = Vec3(1.0);
    t.lobes[0].centre = {Vec3(0, 0, 1), glm::normalize(Vec3(1, 0, 1)), glm::normalize(Vec3(-1, 0, 1))};
    t.lobes[0].bandwidth = {5.0, 5.0, 5.0};
    const auto params = encode_params(k3, t);
    // Pairs sharing the half vector (0, 0, 1): wi and wo mirror images, rotated about z.
    std::vector<double> values;
    for (double phi : {0.0, 90.0}) {
        const Vec3 wi = direction_from_angles({45, phi}), wo = direction_from_angles({45, phi + 180});
        values.push_back(srbf_predict(k3, params.data(), wi, wo)[0]);
    }
    EXPECT_GT(std::abs(values[0] - values[1]), 0.05) << "the halfway set distinguishes pairs with equal h";
}

TEST(SrbfModel, GradientMatchesCentralDifferencesAndAutodiffAtRandomPoints) {
    std::mt19937_64 rng(5);
    for (uint32_t J : {1u, 5u})
        for (uint32_t K : {1u, 2u, 3u, 4u})
            for (Reparam r : {Reparam::optimal, Reparam::halfway, Reparam::mirror}) {
                const ModelShape shape{J, K, r};
                const Problem p = random_problem(shape, 40, J * 100 + K, /*weighted=*/K % 2 == 0);
                check_gradient(p, random_params(shape, rng), kCentralTolerance, shape.describe());
            }
}

TEST(SrbfModel, GradientAtDegeneratePoints) {
    std::mt19937_64 rng(11);
    const ModelShape shape{4, 3, Reparam::optimal};
    std::vector<double> x = random_params(shape, rng);
    Problem p = random_problem(shape, 12, 3);
    // wi = wo, with alpha at the bound nearest b = -a.
    p.lights[0] = p.views[0] = direction_from_angles({30, 40});
    p.lights[1] = p.views[1] = {0, 0, 1};
    std::vector<double> near_singular = x;
    for (uint32_t k = 0; k < 3; ++k) near_singular[k] = 12.0;  // alpha ~ 125 degrees
    check_gradient(p, near_singular, kCentralTolerance, "wi = wo, alpha at its upper bound");
    for (uint32_t k = 0; k < 3; ++k) near_singular[k] = -12.0;  // ~ -35 degrees
    check_gradient(p, near_singular, kCentralTolerance, "wi = wo, alpha at its lower bound");
    // Opposite grazing directions with a = b: a wi + b wo = 0 exactly; psi and its gradient finite.
    // (Central differences cannot resolve the eps^-1.5 curvature there: autodiff alone checks it.)
    Problem grazing = p;
    grazing.lights[2] = {1, 0, 0};
    grazing.views[2] = {-1, 0, 0};
    std::vector<double> halfway = x;
    for (uint32_t k = 0; k < 3; ++k) halfway[k] = u_of_alpha(M_PI / 4);
    check_gradient(grazing, halfway, std::numeric_limits<double>::infinity(), "opposite grazing directions, a = b");
    // theta = 89.9 degrees.
    Problem low = p;
    for (std::size_t s = 0; s < low.lights.size(); ++s) {
        low.lights[s] = direction_from_angles({89.9, 30.0 * s});
        low.views[s] = direction_from_angles({89.9, 200 + 17.0 * s});
    }
    check_gradient(low, x, kCentralTolerance, "theta = 89.9");
    // lambda at its bounds.
    for (double s : {-25.0, 25.0}) {
        std::vector<double> bounded = x;
        for (uint32_t j = 0; j < shape.lobes; ++j)
            for (uint32_t k = 0; k < shape.modes; ++k) bounded[SRBF_S_OFFSET(3, j, k)] = s;
        check_gradient(p, bounded, kCentralTolerance, cat("lambda at its ", s < 0 ? "lower" : "upper", " bound"));
    }
    // All-zero, saturated and HDR data.
    for (const char* kind : {"zero", "saturated", "hdr"}) {
        Problem d = p;
        std::mt19937_64 data_rng(1);
        for (float& v : d.data)
            v = kind[0] == 'z' ? 0.0f : kind[0] == 's' ? 1.0f : float(std::pow(10.0, 4.0 * double(data_rng() % 1000) / 1000.0 - 2.0));
        check_gradient(d, x, kCentralTolerance, cat(kind, " data"));
    }
}

TEST(SrbfModel, NoNanOrInfAnywhereOnRandomAndExtremePoints) {
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> u(0, 1);
    std::size_t points = 0;
    for (const ModelShape shape : {ModelShape{3, 3, Reparam::optimal}, ModelShape{2, 4, Reparam::mirror},
                                   ModelShape{4, 1, Reparam::halfway}}) {
        Problem p = random_problem(shape, 16, 7);
        p.lights[0] = {1, 0, 0};  // opposite grazing pair, wi = wo pair
        p.views[0] = {-1, 0, 0};
        p.lights[1] = p.views[1] = {0, 0, 1};
        p.data[5] = 1e4f;
        std::vector<double> gradient(shape.param_count());
        for (int i = 0; i < 100000 / 3; ++i, ++points) {
            std::vector<double> x(shape.param_count());
            for (double& v : x) {
                const double pick = u(rng);
                // Mostly moderate values, with the extremes the optimiser can reach: huge |u|, |s|,
                // tiny or huge q, large amplitudes.
                v = pick < 0.05 ? (u(rng) < 0.5 ? -1.0 : 1.0) * 1e6 : pick < 0.1 ? 1e-30 : (u(rng) - 0.5) * 60;
            }
            const double e = srbf_objective(shape, x, p.samples(), p.data, gradient);
            ASSERT_TRUE(std::isfinite(e)) << shape.describe() << " point " << i;
            for (double g : gradient) ASSERT_TRUE(std::isfinite(g)) << shape.describe() << " point " << i;
        }
    }
    EXPECT_GE(points, 99999u);
}

}  // namespace
}  // namespace btf
