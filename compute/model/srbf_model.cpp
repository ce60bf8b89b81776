#include "model/srbf_model.h"

#include <algorithm>
#include <numbers>

#include "base/error.h"

namespace btf {
namespace {

constexpr double kDegree = std::numbers::pi / 180.0;
const double kLogLambdaMin = std::log(SRBF_LAMBDA_MIN);
const double kLogLambdaRange = std::log(SRBF_LAMBDA_MAX / SRBF_LAMBDA_MIN);
constexpr double kAlphaRange = SRBF_ALPHA_MAX - SRBF_ALPHA_MIN;

double logit(double p) { return std::log(p / (1.0 - p)); }

Vec3 to_vec(const Vec3T<double>& v) { return {v[0], v[1], v[2]}; }

}  // namespace

std::string_view reparam_name(Reparam r) {
    switch (r) {
        case Reparam::optimal: return "optimal";
        case Reparam::halfway: return "halfway";
        case Reparam::mirror: return "mirror";
    }
    return "?";
}

std::optional<Reparam> parse_reparam(std::string_view name) {
    for (Reparam r : {Reparam::optimal, Reparam::halfway, Reparam::mirror})
        if (reparam_name(r) == name) return r;
    return std::nullopt;
}

void ModelShape::validate() const {
    require(lobes >= 1 && lobes <= SRBF_MAX_LOBES, "lobes (J) must be 1..", SRBF_MAX_LOBES, ", got ", lobes);
    require(modes >= 1 && modes <= SRBF_MAX_MODES, "modes (K) must be 1..", SRBF_MAX_MODES, ", got ", modes);
}

std::string ModelShape::describe() const { return cat("J=", lobes, " K=", modes, " ", reparam_name(reparam)); }

double sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }
double lambda_of(double s) { return std::exp(kLogLambdaMin + kLogLambdaRange * sigmoid(s)); }
double alpha_of(double u) { return mode_angle(u); }

double s_of_lambda(double lambda) {
    // Clamped a little inside the bounds: the sigmoid reaches them only at infinity.
    const double p = (std::log(std::clamp(lambda, SRBF_LAMBDA_MIN, SRBF_LAMBDA_MAX)) - kLogLambdaMin) / kLogLambdaRange;
    return logit(std::clamp(p, 1e-9, 1.0 - 1e-9));
}

double u_of_alpha(double alpha) {
    return logit(std::clamp((alpha - SRBF_ALPHA_MIN) / kAlphaRange, 1e-9, 1.0 - 1e-9)) / SRBF_ALPHA_STEEPNESS;
}

double start_alpha(Reparam reparam, uint32_t mode) {
    static constexpr double linear[SRBF_MAX_MODES] = {45.0, 0.0, 90.0, -26.565051177077990};  // atan2(-1/2, 1)
    static constexpr double mirror[SRBF_MAX_MODES] = {45.0, 0.0, 90.0, 45.0};
    require(mode < SRBF_MAX_MODES, "mode ", mode, " is out of range");
    return (reparam == Reparam::mirror ? mirror[mode] : linear[mode]) * kDegree;
}

SrbfTexel decode_params(const ModelShape& shape, std::span<const double> params) {
    shape.validate();
    require(params.size() == shape.param_count(), "parameter vector holds ", params.size(), " values, ", shape.describe(),
            " has ", shape.param_count());
    SrbfTexel t;
    for (uint32_t k = 0; k < shape.modes; ++k) t.alpha[k] = alpha_of(params[k]);
    t.lobes.resize(shape.lobes);
    for (uint32_t j = 0; j < shape.lobes; ++j) {
        const double* lobe = params.data() + shape.lobe_offset(j);
        SrbfLobe& l = t.lobes[j];
        l.amplitude = {lobe[0], lobe[1], lobe[2]};
        for (uint32_t k = 0; k < shape.modes; ++k) {
            const double* q = lobe + 3 + 4 * k;
            l.centre[k] = to_vec(smooth_normalize(Vec3T<double>{q[0], q[1], q[2]}, SRBF_XI_EPS));
            l.bandwidth[k] = lambda_of(q[3]);
        }
    }
    return t;
}

std::vector<double> encode_params(const ModelShape& shape, const SrbfTexel& t) {
    shape.validate();
    require(t.lobes.size() == shape.lobes, "model has ", t.lobes.size(), " lobes, ", shape.describe(), " expects ",
            shape.lobes);
    std::vector<double> params(shape.param_count());
    for (uint32_t k = 0; k < shape.modes; ++k) params[k] = u_of_alpha(t.alpha[k]);
    for (uint32_t j = 0; j < shape.lobes; ++j) {
        double* lobe = params.data() + shape.lobe_offset(j);
        const SrbfLobe& l = t.lobes[j];
        lobe[0] = l.amplitude.x, lobe[1] = l.amplitude.y, lobe[2] = l.amplitude.z;
        for (uint32_t k = 0; k < shape.modes; ++k) {
            double* q = lobe + 3 + 4 * k;
            const double n = glm::length(l.centre[k]);
            require(n > 0, "lobe ", j, " mode ", k, ": centre is the zero vector");
            q[0] = l.centre[k].x / n, q[1] = l.centre[k].y / n, q[2] = l.centre[k].z / n;
            q[3] = s_of_lambda(l.bandwidth[k]);
        }
    }
    return params;
}

double srbf_objective(const ModelShape& shape, std::span<const double> params, const SampleDirections& samples,
                      std::span<const float> data, std::span<double> gradient) {
    shape.validate();
    const std::size_t S = samples.size(), P = shape.param_count();
    require(params.size() == P, "srbf_objective: ", params.size(), " parameters, ", shape.describe(), " has ", P);
    require(samples.views.size() == S, "srbf_objective: ", S, " lights but ", samples.views.size(), " views");
    require(samples.weights.empty() || samples.weights.size() == S, "srbf_objective: ", samples.weights.size(),
            " weights for ", S, " samples");
    require(data.size() == S * 3, "srbf_objective: ", data.size(), " data values for ", S, " RGB samples");
    require(gradient.empty() || gradient.size() == P, "srbf_objective: gradient holds ", gradient.size(), ", need ", P);
    const uint32_t J = shape.lobes, K = shape.modes;
    const bool want_gradient = !gradient.empty();

    // Per-texel quantities that do not depend on the sample.
    struct Mode {
        double alpha, a, b;
        bool linear;
    };
    std::array<Mode, SRBF_MAX_MODES> modes{};
    for (uint32_t k = 0; k < K; ++k) {
        modes[k].alpha = alpha_of(params[k]);
        modes[k].a = std::cos(modes[k].alpha);
        modes[k].b = std::sin(modes[k].alpha);
        modes[k].linear = !(shape.reparam == Reparam::mirror && k == 0);
    }
    struct LobeMode {
        Vec3 q, xi;
        double n, lambda;
    };
    std::vector<LobeMode> lm(std::size_t{J} * K);
    for (uint32_t j = 0; j < J; ++j)
        for (uint32_t k = 0; k < K; ++k) {
            const double* q = params.data() + SRBF_Q_OFFSET(K, j, k);
            LobeMode& m = lm[j * K + k];
            m.q = {q[0], q[1], q[2]};
            m.n = std::sqrt(glm::dot(m.q, m.q) + SRBF_XI_EPS);
            m.xi = m.q / m.n;
            m.lambda = lambda_of(q[3]);
        }

    auto amplitude_of = [&](uint32_t j) {
        const double* f = params.data() + SRBF_F_OFFSET(K, j);
        return Vec3(f[0], f[1], f[2]);
    };

    // Accumulators of dE/d(model quantity), chained to the unconstrained variables at the end.
    std::vector<Vec3> d_amplitude(J, Vec3(0.0));
    std::vector<Vec3> d_centre(std::size_t{J} * K, Vec3(0.0));
    std::vector<double> d_lambda(std::size_t{J} * K, 0.0);
    std::array<double, SRBF_MAX_MODES> d_alpha{};
    std::vector<double> g(J), dots(std::size_t{J} * K);

    double objective = 0;
    for (std::size_t s = 0; s < S; ++s) {
        const double w = samples.weights.empty() ? 1.0 : double{samples.weights[s]};
        if (w == 0) continue;
        const Vec3& wi = samples.lights[s];
        const Vec3& wo = samples.views[s];
        std::array<Vec3, SRBF_MAX_MODES> v{}, psi{};
        std::array<double, SRBF_MAX_MODES> m{};
        for (uint32_t k = 0; k < K; ++k) {
            if (modes[k].linear) {
                v[k] = modes[k].a * wi + modes[k].b * wo;
                m[k] = std::sqrt(glm::dot(v[k], v[k]) + SRBF_PSI_EPS);
                psi[k] = v[k] / m[k];
            } else {
                psi[k] = {-wi.x, -wi.y, wi.z};
            }
        }
        Vec3 prediction(0.0);
        for (uint32_t j = 0; j < J; ++j) {
            double exponent = 0;
            for (uint32_t k = 0; k < K; ++k) {
                const LobeMode& x = lm[j * K + k];
                dots[j * K + k] = glm::dot(psi[k], x.xi);
                exponent += x.lambda * (dots[j * K + k] - 1.0);
            }
            g[j] = std::exp(exponent);
            prediction += amplitude_of(j) * g[j];
        }
        const Vec3 residual = Vec3(data[3 * s], data[3 * s + 1], data[3 * s + 2]) - prediction;
        objective += w * glm::dot(residual, residual);
        if (!want_gradient) continue;

        const Vec3 wr = -2.0 * w * residual;  // dE/d(prediction)
        std::array<Vec3, SRBF_MAX_MODES> d_psi{};
        for (uint32_t j = 0; j < J; ++j) {
            const Vec3 amplitude = amplitude_of(j);
            d_amplitude[j] += wr * g[j];
            const double d_exponent = glm::dot(wr, amplitude) * g[j];
            for (uint32_t k = 0; k < K; ++k) {
                const LobeMode& x = lm[j * K + k];
                d_lambda[j * K + k] += d_exponent * (dots[j * K + k] - 1.0);
                d_centre[j * K + k] += d_exponent * x.lambda * psi[k];
                d_psi[k] += d_exponent * x.lambda * x.xi;
            }
        }
        for (uint32_t k = 0; k < K; ++k) {
            if (!modes[k].linear) continue;
            // psi = v / m, m = sqrt(|v|^2 + eps): dE/dv = (h - v (v.h) / m^2) / m
            const Vec3 d_v = (d_psi[k] - v[k] * (glm::dot(v[k], d_psi[k]) / (m[k] * m[k]))) / m[k];
            const Vec3 dv_dalpha = -modes[k].b * wi + modes[k].a * wo;
            d_alpha[k] += glm::dot(d_v, dv_dalpha);
        }
    }
    if (!want_gradient) return objective;

    std::fill(gradient.begin(), gradient.end(), 0.0);
    for (uint32_t k = 0; k < K; ++k) {
        const double sg = sigmoid(SRBF_ALPHA_STEEPNESS * params[k]);
        gradient[k] = d_alpha[k] * kAlphaRange * SRBF_ALPHA_STEEPNESS * sg * (1.0 - sg);
    }
    for (uint32_t j = 0; j < J; ++j) {
        double* lobe = gradient.data() + shape.lobe_offset(j);
        lobe[0] = d_amplitude[j].x, lobe[1] = d_amplitude[j].y, lobe[2] = d_amplitude[j].z;
        for (uint32_t k = 0; k < K; ++k) {
            const LobeMode& x = lm[j * K + k];
            const Vec3& h = d_centre[j * K + k];
            // xi = q / n, n = sqrt(|q|^2 + eps): dE/dq = (h - q (q.h) / n^2) / n
            const Vec3 d_q = (h - x.q * (glm::dot(x.q, h) / (x.n * x.n))) / x.n;
            const double sg = sigmoid(params[SRBF_S_OFFSET(K, j, k)]);
            double* q = lobe + 3 + 4 * k;
            q[0] = d_q.x, q[1] = d_q.y, q[2] = d_q.z;
            q[3] = d_lambda[j * K + k] * x.lambda * kLogLambdaRange * sg * (1.0 - sg);
        }
    }
    return objective;
}

std::vector<double> srbf_reconstruct(const ModelShape& shape, std::span<const double> params,
                                     const SampleDirections& samples) {
    shape.validate();
    require(params.size() == shape.param_count(), "srbf_reconstruct: ", params.size(), " parameters, ",
            shape.describe(), " has ", shape.param_count());
    std::vector<double> out(samples.size() * 3);
    for (std::size_t s = 0; s < samples.size(); ++s) {
        const auto rgb = srbf_predict(shape, params.data(), samples.lights[s], samples.views[s]);
        for (std::size_t c = 0; c < 3; ++c) out[3 * s + c] = rgb[c];
    }
    return out;
}

std::vector<double> default_params(const ModelShape& shape) {
    shape.validate();
    SrbfTexel t;
    for (uint32_t k = 0; k < shape.modes; ++k) t.alpha[k] = start_alpha(shape.reparam, k);
    t.lobes.resize(shape.lobes);
    for (uint32_t j = 0; j < shape.lobes; ++j) {
        // A Fibonacci spiral over the upper hemisphere: distinct, deterministic centres.
        const double z = 1.0 - (j + 0.5) / shape.lobes;
        const double r = std::sqrt(1.0 - z * z), phi = j * std::numbers::pi * (3.0 - std::sqrt(5.0));
        for (uint32_t k = 0; k < shape.modes; ++k) {
            t.lobes[j].centre[k] = {r * std::cos(phi + k), r * std::sin(phi + k), z};
            t.lobes[j].bandwidth[k] = 4.0;
        }
    }
    return encode_params(shape, t);
}

std::vector<double> select_lobes(const ModelShape& shape, std::span<const double> params, std::size_t texels,
                                 std::span<const uint32_t> kept) {
    const std::size_t P = shape.param_count(), stride = SRBF_LOBE_STRIDE(std::size_t{shape.modes});
    require(params.size() == texels * P, "select_lobes: ", params.size(), " values for ", texels, " texels of ", P);
    require(!kept.empty(), "select_lobes: no lobe kept");
    for (std::size_t i = 0; i < kept.size(); ++i)
        require(kept[i] < shape.lobes && (i == 0 || kept[i] > kept[i - 1]), "select_lobes: lobe list must be ascending in 0..",
                shape.lobes - 1);
    const std::size_t out_P = shape.modes + kept.size() * stride;
    std::vector<double> out(texels * out_P);
    for (std::size_t t = 0; t < texels; ++t) {
        const double* in = &params[t * P];
        double* o = &out[t * out_P];
        std::copy_n(in, shape.modes, o);
        for (std::size_t i = 0; i < kept.size(); ++i)
            std::copy_n(in + shape.lobe_offset(kept[i]), stride, o + shape.modes + i * stride);
    }
    return out;
}

}  // namespace btf
