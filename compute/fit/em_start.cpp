#include "fit/em_start.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Dense>

#include "base/error.h"

namespace btf {
namespace {

// G_j(s) for every lobe and sample (the lobes without their amplitudes).
Eigen::MatrixXd lobe_values(const ModelShape& shape, std::span<const double> params, const SampleDirections& samples) {
    const std::size_t S = samples.size();
    const SrbfTexel t = decode_params(shape, params);
    Eigen::MatrixXd G{static_cast<Eigen::Index>(S), static_cast<Eigen::Index>(shape.lobes)};
    for (std::size_t s = 0; s < S; ++s) {
        std::array<Vec3, SRBF_MAX_MODES> psi;
        for (uint32_t k = 0; k < shape.modes; ++k) {
            const auto p = mode_direction(shape, params.data(), k, samples.lights[s], samples.views[s]);
            psi[k] = {p[0], p[1], p[2]};
        }
        for (uint32_t j = 0; j < shape.lobes; ++j) {
            double exponent = 0;
            for (uint32_t k = 0; k < shape.modes; ++k)
                exponent += t.lobes[j].bandwidth[k] * (glm::dot(psi[k], t.lobes[j].centre[k]) - 1.0);
            G(static_cast<Eigen::Index>(s), static_cast<Eigen::Index>(j)) = std::exp(exponent);
        }
    }
    return G;
}

double weight_of(const SampleDirections& samples, std::size_t s) {
    return samples.weights.empty() ? 1.0 : double(samples.weights[s]);
}

}  // namespace

AmplitudeSystem srbf_gram(const ModelShape& shape, std::span<const double> params, const SampleDirections& samples,
                          std::span<const float> data) {
    const std::size_t S = samples.size(), J = shape.lobes;
    require(data.size() == S * 3, "srbf_gram: ", data.size(), " values for ", S, " RGB samples");
    const Eigen::MatrixXd G = lobe_values(shape, params, samples);
    Eigen::VectorXd w{static_cast<Eigen::Index>(S)};
    Eigen::MatrixXd T{static_cast<Eigen::Index>(S), 3};
    for (std::size_t s = 0; s < S; ++s) {
        w(Eigen::Index(s)) = weight_of(samples, s);
        for (std::size_t c = 0; c < 3; ++c) T(Eigen::Index(s), Eigen::Index(c)) = data[3 * s + c];
    }
    const Eigen::MatrixXd A = G.transpose() * w.asDiagonal() * G;
    const Eigen::MatrixXd B = G.transpose() * w.asDiagonal() * T;
    AmplitudeSystem out;
    out.A.resize(J * J);
    out.B.resize(J * 3);
    for (std::size_t j = 0; j < J; ++j) {
        for (std::size_t l = 0; l < J; ++l) out.A[j * J + l] = A(Eigen::Index(j), Eigen::Index(l));
        for (std::size_t c = 0; c < 3; ++c) out.B[j * 3 + c] = B(Eigen::Index(j), Eigen::Index(c));
    }
    return out;
}

void solve_amplitude_system(const ModelShape& shape, const AmplitudeSystem& system, std::span<double> params) {
    const auto J = static_cast<Eigen::Index>(shape.lobes);
    require(system.A.size() == std::size_t(J * J) && system.B.size() == std::size_t(J * 3), "solve_amplitude_system: ",
            "the system does not have ", J, " lobes");
    Eigen::MatrixXd A = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(system.A.data(), J, J);
    const Eigen::MatrixXd B = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(system.B.data(), J, 3);
    A.diagonal().array() += 1e-6 * (A.trace() / double(J) + 1e-12);
    const Eigen::MatrixXd F = A.ldlt().solve(B);
    for (uint32_t j = 0; j < shape.lobes; ++j)
        for (std::size_t c = 0; c < 3; ++c) params[shape.lobe_offset(j) + c] = F(Eigen::Index(j), Eigen::Index(c));
}

void solve_amplitudes(const ModelShape& shape, std::span<double> params, const SampleDirections& samples,
                      std::span<const float> data) {
    solve_amplitude_system(shape, srbf_gram(shape, params, samples, data), params);
}

std::vector<double> em_start(const ModelShape& shape, const SampleDirections& samples, std::span<const float> data,
                             int iterations) {
    shape.validate();
    const std::size_t S = samples.size(), J = shape.lobes, K = shape.modes;
    require(S > 0 && data.size() == S * 3, "em_start: ", data.size(), " values for ", S, " RGB samples");
    std::vector<double> params = default_params(shape);
    SrbfTexel texel = decode_params(shape, params);
    // Luminance as the density, and every sample's mode directions (fixed: the angles do not move).
    std::vector<double> density(S);
    std::vector<Vec3> psi(S * K);
    double total = 0;
    for (std::size_t s = 0; s < S; ++s) {
        density[s] = weight_of(samples, s) * std::max(0.0, (double(data[3 * s]) + double(data[3 * s + 1]) + double(data[3 * s + 2])) / 3.0);
        total += density[s];
        for (uint32_t k = 0; k < K; ++k) {
            const auto p = mode_direction(shape, params.data(), k, samples.lights[s], samples.views[s]);
            psi[s * K + k] = {p[0], p[1], p[2]};
        }
    }
    if (total > 0) {
        std::vector<double> weight(J, total / double(J));  // A_j
        Eigen::MatrixXd r{static_cast<Eigen::Index>(S), static_cast<Eigen::Index>(J)};
        for (int it = 0; it < iterations; ++it) {
            // E step.
            params = encode_params(shape, texel);
            const Eigen::MatrixXd G = lobe_values(shape, params, samples);
            for (std::size_t s = 0; s < S; ++s) {
                double sum = 0;
                for (std::size_t j = 0; j < J; ++j) sum += r(Eigen::Index(s), Eigen::Index(j)) = weight[j] * G(Eigen::Index(s), Eigen::Index(j));
                for (std::size_t j = 0; j < J; ++j)
                    r(Eigen::Index(s), Eigen::Index(j)) = sum > 1e-300 ? r(Eigen::Index(s), Eigen::Index(j)) / sum : 1.0 / double(J);
            }
            // M step.
            for (std::size_t j = 0; j < J; ++j) {
                double mass = 0, lobe_sum = 0;
                std::vector<Vec3> mean(K, Vec3(0.0));
                for (std::size_t s = 0; s < S; ++s) {
                    const double m = r(Eigen::Index(s), Eigen::Index(j)) * density[s];
                    mass += m;
                    lobe_sum += G(Eigen::Index(s), Eigen::Index(j));
                    for (uint32_t k = 0; k < K; ++k) mean[k] += m * psi[s * K + k];
                }
                if (mass <= 1e-12 * total) continue;  // an empty lobe keeps its place
                weight[j] = mass / std::max(lobe_sum, 1e-12);
                for (uint32_t k = 0; k < K; ++k) {
                    const Vec3 m = mean[k] / mass;
                    const double R = std::min(glm::length(m), 1.0 - 1e-9);
                    if (R < 1e-9) continue;
                    texel.lobes[j].centre[k] = m / R;
                    texel.lobes[j].bandwidth[k] = std::clamp(R * (3 - R * R) / (1 - R * R), SRBF_LAMBDA_MIN, SRBF_LAMBDA_MAX);
                }
            }
        }
        params = encode_params(shape, texel);
    }
    solve_amplitudes(shape, params, samples, data);
    return params;
}

}  // namespace btf
