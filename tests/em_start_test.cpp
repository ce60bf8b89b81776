// The EM start (compute/fit/em_start.h): it finds a single lobe's centre and a bandwidth of the right
// size, and its amplitudes are the least-squares ones.
#include "fit/em_start.h"

#include <cmath>
#include <iostream>

#include <gtest/gtest.h>

namespace btf {
namespace {

TEST(EmStart, FindsASingleLobeAndSolvesItsAmplitude) {
    // Data from one K = 1 lobe in the half vector (halfway mode 0), centre 20 degrees off the normal.
    const ModelShape shape{1, 1, Reparam::halfway};
    const Vec3 centre = direction_from_angles({20, 70});
    SrbfTexel truth;
    truth.alpha[0] = start_alpha(Reparam::halfway, 0);
    truth.lobes.resize(1);
    truth.lobes[0].amplitude = {0.8, 0.5, 0.2};
    truth.lobes[0].centre[0] = centre;
    truth.lobes[0].bandwidth[0] = 20.0;
    const auto truth_params = encode_params(shape, truth);
    std::vector<Vec3> lights, views;
    const DirectionSet bonn = DirectionSet::bonn81();
    for (std::size_t v = 0; v < 81; ++v)
        for (std::size_t l = 0; l < 81; ++l) lights.push_back(bonn[l]), views.push_back(bonn[v]);
    const SampleDirections samples{lights, views, {}};
    const auto values = srbf_reconstruct(shape, truth_params, samples);
    const std::vector<float> data(values.begin(), values.end());

    const auto params = em_start(shape, samples, data, 30);
    const SrbfTexel fit = decode_params(shape, params);
    const double angle = std::acos(std::clamp(glm::dot(fit.lobes[0].centre[0], centre), -1.0, 1.0)) * 180 / M_PI;
    std::cout << "EM: centre " << angle << " degrees off, bandwidth " << fit.lobes[0].bandwidth[0] << " (truth 20), amplitude "
              << fit.lobes[0].amplitude.x << " (truth 0.8)\n";
    EXPECT_LT(angle, 3.0);
    // A vMF moment estimate on a sampled, truncated hemisphere: the right order, not exact.
    EXPECT_GT(fit.lobes[0].bandwidth[0], 5.0);
    EXPECT_LT(fit.lobes[0].bandwidth[0], 80.0);
    // Amplitudes are the least-squares ones for the found lobe: the residual is orthogonal to it.
    const auto recon = srbf_reconstruct(shape, params, samples);
    std::vector<double> unit = params;
    unit[shape.lobe_offset(0)] = 1, unit[shape.lobe_offset(0) + 1] = 0, unit[shape.lobe_offset(0) + 2] = 0;
    const auto g = srbf_reconstruct(shape, unit, samples);
    double dot = 0, norm = 0;
    for (std::size_t s = 0; s < lights.size(); ++s) {
        dot += (data[3 * s] - recon[3 * s]) * g[3 * s];
        norm += data[3 * s] * g[3 * s];
    }
    EXPECT_LT(std::abs(dot), 1e-6 * std::abs(norm));
    // Zero steps: the default spread with least-squares amplitudes.
    const auto spread = em_start(shape, samples, data, 0);
    const auto d = default_params(shape);
    for (std::size_t i = 0; i < d.size(); ++i)
        if (i < shape.lobe_offset(0) || i >= shape.lobe_offset(0) + 3) {
            EXPECT_DOUBLE_EQ(spread[i], d[i]) << i;
        }
}

}  // namespace
}  // namespace btf
