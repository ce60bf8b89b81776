// The multivariate Gaussian SRBF model of one texel (thesis §3.2, DESIGN.md §2) and its double-
// precision CPU evaluation: the reference for every number the shaders compute.
//
//   psi_k(wi, wo) = normalize(a_k wi + b_k wo)            (mode 0 of `mirror`: the mirror of wi)
//   T(wi, wo)     = sum_j F_j exp( sum_k lambda_jk (psi_k . xi_jk - 1) )
//
// The parameters the optimiser sees are unconstrained (layout and bounds: shaders/srbf_layout.h):
// (a_k, b_k) = (cos, sin) alpha_k with alpha_k a sigmoid of u_k inside [-35, 125] degrees, away from
// the singular b = -a; lambda_jk a log-space sigmoid of s_jk inside [0.01, 1000]; xi_jk = q_jk/|q_jk|;
// F_j free (negative lobes allowed; renderers clamp predictions at 0). Why: bounded smooth maps keep
// every evaluation finite for any parameter vector (tested on 10^5 random points), need no
// constrained optimiser, and keep exp's argument <= 0.
//
// Reparameterizations (the thesis compares the first two):
//   halfway  fixed angles: mode 0 the half vector h = normalize(wi + wo), then wi, then wo, then
//            normalize(wi - wo/2) (alpha = 45, 0, 90, -26.57 degrees). Not "every mode h", which
//            collapses K lobes into one.
//   optimal  the same start, alpha_k fitted per texel.
//   mirror   fixed: mode 0 the mirror direction of wi about the normal, then the halfway set's
//            wi, wo, h (a further baseline).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "model/directions.h"
#include "srbf_layout.h"  // shaders/, shared with the GLSL kernels

namespace btf {

enum class Reparam { optimal, halfway, mirror };
std::string_view reparam_name(Reparam r);
std::optional<Reparam> parse_reparam(std::string_view name);

struct ModelShape {
    uint32_t lobes = 20;  // J, 1..64
    uint32_t modes = 3;   // K, 1..4 (1: the univariate SRBF)
    Reparam reparam = Reparam::optimal;

    std::size_t param_count() const { return SRBF_PARAMS(std::size_t{lobes}, std::size_t{modes}); }
    std::size_t lobe_offset(uint32_t j) const { return SRBF_LOBE_OFFSET(std::size_t{modes}, std::size_t{j}); }
    // Whether the optimiser moves alpha_k (only `optimal`); fixed sets keep their start angles.
    bool fits_angles() const { return reparam == Reparam::optimal; }
    // Throws btf::Error naming the bad field.
    void validate() const;
    std::string describe() const;  // "J=20 K=3 optimal"
};

// The maps from the optimiser's variables to the model's quantities, and back (inputs clamped to
// the bounds).
double sigmoid(double x);
double lambda_of(double s);
double s_of_lambda(double lambda);
double alpha_of(double u);
double u_of_alpha(double alpha_radians);
// The angle slot k starts at (radians). halfway and optimal: 45, 0, 90, -26.57 degrees (h, wi, wo,
// normalize(wi - wo/2)); mirror: slot 0 unused (mode 0 is the mirror of wi), then 0, 90, 45.
double start_alpha(Reparam reparam, uint32_t mode);

// One texel's model in its own terms.
struct SrbfLobe {
    Vec3 amplitude{0.0};                     // F_j, RGB
    std::array<Vec3, SRBF_MAX_MODES> centre;   // xi_jk, unit
    std::array<double, SRBF_MAX_MODES> bandwidth{};  // lambda_jk
};
struct SrbfTexel {
    std::array<double, SRBF_MAX_MODES> alpha{};  // radians
    std::vector<SrbfLobe> lobes;
};
SrbfTexel decode_params(const ModelShape& shape, std::span<const double> params);
std::vector<double> encode_params(const ModelShape& shape, const SrbfTexel& texel);

// The parameters of `texels` texels (row-major, shape.param_count() each) with only the lobes in
// `kept` (ascending lobe indices), in that order: the mode angles stay, the other lobes' blocks go.
// The result belongs to the shape with lobes = kept.size().
std::vector<double> select_lobes(const ModelShape& shape, std::span<const double> params, std::size_t texels,
                                 std::span<const uint32_t> kept);

// The directions of one texel's samples (shared by all texels of a level) and optional weights.
struct SampleDirections {
    std::span<const Vec3> lights;    // wi per sample
    std::span<const Vec3> views;     // wo per sample
    std::span<const float> weights;  // empty: all 1; else one per sample, >= 0
    std::size_t size() const { return lights.size(); }
};

// ---- forward model, templated on the scalar so that tests can differentiate it automatically ----

template <class T>
using Vec3T = std::array<T, 3>;

template <class T>
T dot3(const Vec3T<T>& a, const Vec3T<T>& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

template <class T>
Vec3T<T> smooth_normalize(const Vec3T<T>& v, double eps) {
    using std::sqrt;
    const T inv = T(1.0) / sqrt(dot3(v, v) + T(eps));
    return {v[0] * inv, v[1] * inv, v[2] * inv};
}

// alpha_k from its variable u_k (srbf_layout.h): the one C++ definition of the map.
template <class T>
T mode_angle(const T& u) {
    using std::exp;
    return T(SRBF_ALPHA_MIN) + T(SRBF_ALPHA_MAX - SRBF_ALPHA_MIN) / (T(1.0) + exp(-T(SRBF_ALPHA_STEEPNESS) * u));
}

// Whether mode k is a linear combination a wi + b wo (else the mirror of wi about the normal).
inline bool mode_is_linear(Reparam reparam, uint32_t k) { return !(reparam == Reparam::mirror && k == 0); }

// psi_k of a mode with angle alpha (radians) for one direction pair: the one definition that
// srbf_predict and PlaneModel (model_filter.h) evaluate.
template <class T>
Vec3T<T> mode_psi(Reparam reparam, uint32_t k, const T& alpha, const Vec3& wi, const Vec3& wo) {
    using std::cos;
    using std::sin;
    if (!mode_is_linear(reparam, k)) {
        const Vec3T<T> m{T(-wi.x), T(-wi.y), T(wi.z)};
        return m;  // already unit
    }
    const T a = cos(alpha), b = sin(alpha);
    const Vec3T<T> v{a * wi.x + b * wo.x, a * wi.y + b * wo.y, a * wi.z + b * wo.z};
    return smooth_normalize(v, SRBF_PSI_EPS);
}

// psi_k for one direction pair, from the optimiser's variables.
template <class T>
Vec3T<T> mode_direction(const ModelShape& shape, const T* params, uint32_t k, const Vec3& wi, const Vec3& wo) {
    return mode_is_linear(shape.reparam, k) ? mode_psi(shape.reparam, k, mode_angle(params[k]), wi, wo)
                                            : mode_psi(shape.reparam, k, T(0.0), wi, wo);
}

// One mode's term of a lobe's exponent, lambda (psi . xi - 1) with xi unit: <= 0 (thesis eq. 3.6).
template <class T>
T lobe_exponent_term(const T& lambda, const Vec3T<T>& psi, const Vec3T<T>& xi) {
    return lambda * (dot3(psi, xi) - T(1.0));
}

// The model's RGB value at (wi, wo).
template <class T>
Vec3T<T> srbf_predict(const ModelShape& shape, const T* params, const Vec3& wi, const Vec3& wo) {
    using std::exp;
    std::array<Vec3T<T>, SRBF_MAX_MODES> psi;
    for (uint32_t k = 0; k < shape.modes; ++k) psi[k] = mode_direction(shape, params, k, wi, wo);
    Vec3T<T> rgb{T(0.0), T(0.0), T(0.0)};
    const T log_min = T(std::log(SRBF_LAMBDA_MIN)), log_range = T(std::log(SRBF_LAMBDA_MAX / SRBF_LAMBDA_MIN));
    for (uint32_t j = 0; j < shape.lobes; ++j) {
        const T* lobe = params + shape.lobe_offset(j);
        T exponent = T(0.0);
        for (uint32_t k = 0; k < shape.modes; ++k) {
            const T* q = lobe + 3 + 4 * k;
            const Vec3T<T> xi = smooth_normalize(Vec3T<T>{q[0], q[1], q[2]}, SRBF_XI_EPS);
            const T lambda = exp(log_min + log_range / (T(1.0) + exp(-q[3])));
            exponent += lobe_exponent_term(lambda, psi[k], xi);
        }
        const T g = exp(exponent);
        for (std::size_t c = 0; c < 3; ++c) rgb[c] += lobe[c] * g;
    }
    return rgb;
}

// ---- objective and gradient: the CPU twin of shaders/srbf_objective.comp ----

// E_b (thesis eq. 3.8) of one texel: sum over samples s of w_s * sum_c (data[s*3 + c] - T_c)^2,
// and, when gradient is not empty (size param_count()), dE_b/d(params), analytic, in double.
double srbf_objective(const ModelShape& shape, std::span<const double> params, const SampleDirections& samples,
                      std::span<const float> data, std::span<double> gradient);

// Predictions for every sample (S*3 values), e.g. to measure RMS or write images.
std::vector<double> srbf_reconstruct(const ModelShape& shape, std::span<const double> params,
                                     const SampleDirections& samples);

// A start that every reparameterization shares: angles at the fixed set, the lobe centres spread
// over the sphere by a deterministic spiral, moderate bandwidths, F = 0. (EM replaces it in the fitter.)
std::vector<double> default_params(const ModelShape& shape);

}  // namespace btf
