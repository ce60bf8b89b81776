// Known-model recovery through the whole pipeline: float data rendered from 16 known SRBF models
// (one per texel) is fitted by fit_store from its own start (the coarsest level's lobe spread, no
// prior knowledge of the truth). The objective is not convex, so the test reports how often the
// start finds the true basin (relative RMS < 1e-3) and checks that the fit is close everywhere.
// (Recovery from a start perturbed around the truth, to a relative RMS below 1e-4, on the CPU twin
// and on the device: tests/lbfgs_test.cpp.)
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "image/image.h"
#include "fit/fitter.h"
#include "test_support.h"

namespace btf {
namespace {

TEST(KnownModelFit, TheFitterFromItsOwnStartFindsTheTruthOrComesClose) {
    const ModelShape shape{3, 2, Reparam::optimal};
    constexpr uint32_t W = 4, H = 4;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(0, 1);
    // The truths: one model per texel, lobes of different widths and colours.
    std::vector<std::vector<double>> truth(W * H);
    for (auto& t : truth) {
        SrbfTexel texel;
        texel.alpha = {0.3 + 0.6 * u(rng), 0.1 + 0.3 * u(rng)};
        texel.lobes.resize(shape.lobes);
        for (auto& lobe : texel.lobes) {
            lobe.amplitude = {0.1 + 0.3 * u(rng), 0.05 + 0.3 * u(rng), 0.1 + 0.2 * u(rng)};
            for (uint32_t k = 0; k < shape.modes; ++k) {
                lobe.centre[k] = glm::normalize(Vec3(u(rng) - 0.5, u(rng) - 0.5, 1.0));
                lobe.bandwidth[k] = 2 + 10 * u(rng);
            }
        }
        t = encode_params(shape, texel);
    }
    // The 81 Bonn lights under every 4th Bonn view, as float EXR images listed in a manifest.
    const DirectionSet bonn = DirectionSet::bonn81();
    std::vector<Vec3> lights, views;
    for (std::size_t v = 0; v < 81; v += 4)
        for (std::size_t l = 0; l < 81; ++l) lights.push_back(bonn[l]), views.push_back(bonn[v]);
    const std::size_t S = lights.size();
    std::vector<std::vector<double>> rendered(W * H);
    for (std::size_t t = 0; t < W * H; ++t) rendered[t] = srbf_reconstruct(shape, truth[t], {lights, views, {}});
    test::TempDir dir;
    nlohmann::json samples = nlohmann::json::array();
    for (std::size_t s = 0; s < S; ++s) {
        Image image(W, H, 3);
        for (uint32_t t = 0; t < W * H; ++t)
            for (uint32_t c = 0; c < 3; ++c) image.at(t % W, t / W, c) = float(rendered[t][s * 3 + c]);
        const std::string name = cat("s", s, ".exr");
        write_image(dir / name, image, PixelFormat::float32);
        samples.push_back({{"image", name},
                           {"light", {lights[s].x, lights[s].y, lights[s].z}},
                           {"view", {views[s].x, views[s].y, views[s].z}}});
    }
    test::write_file(dir / "manifest.json",
                     nlohmann::json{{"format", "btf-manifest"}, {"version", 1}, {"samples", samples}}.dump());
    StoreOptions store_options;
    store_options.precision = Precision::fp32;
    const LevelStore store = LevelStore::build(Dataset::open(dir / "manifest.json"), dir / "store", store_options);

    vk::ContextOptions co;
    co.validation = true;
    const vk::Context ctx(co);
    FitOptions o;
    o.shape = shape;
    o.coarsest_level = 0;  // every texel from its own start, no parents
    o.iterations = 200;    // x5 at the coarsest level
    o.c_smooth = 0;        // the truths differ from texel to texel: no smoothness pull
    o.prune_rms = 0;
    const FitResult r = fit_store(ctx, store, o);
    const auto fitted = planes_to_params(r.model.shape, r.model.levels[0].planes, W * H);

    std::size_t in_basin = 0;
    std::vector<double> relative(W * H);
    for (std::size_t t = 0; t < W * H; ++t) {
        const auto fit = srbf_reconstruct(shape, std::span(fitted).subspan(t * shape.param_count(), shape.param_count()),
                                          {lights, views, {}});
        double e = 0, d = 0;
        for (std::size_t i = 0; i < fit.size(); ++i)
            e += (fit[i] - rendered[t][i]) * (fit[i] - rendered[t][i]), d += rendered[t][i] * rendered[t][i];
        relative[t] = std::sqrt(e / d);
        in_basin += relative[t] < 1e-3;
    }
    std::sort(relative.begin(), relative.end());
    std::cout << "known models from the fitter's own start: " << in_basin << " of " << W * H
              << " texels in the true basin (relative RMS < 1e-3); relative RMS best " << relative.front() << ", median "
              << relative[W * H / 2] << ", worst " << relative.back() << "\n";
    EXPECT_LT(relative[W * H / 2], 0.1);  // close where it misses (measured: median 0.039)
    EXPECT_LT(relative.back(), 0.3);
    EXPECT_GE(in_basin, 1u);                // and exact somewhere: the pipeline itself loses nothing
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

}  // namespace
}  // namespace btf
