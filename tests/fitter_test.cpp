// The fitting pipeline on a small synthetic BTF: a full coarse-to-fine fit writes a readable
// model; optimal reparameterization keeps up with halfway and K = 3 beats K = 1 at every level; the
// coarsest level's budget and angle warm-up; cancel and
// stop through the callback.
#include "fit/fitter.h"

#include <algorithm>
#include <iostream>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "fit/em_start.h"
#include "fit/texel_objectives.h"
#include "synth/synth.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;

// Corduroy, 8x8 texels, the 81 Bonn lights under 21 of the Bonn views.
struct SmallSynthetic : test::SyntheticFit {
    SmallSynthetic() : SyntheticFit("corduroy", 8, 4, 32) {}
};

SmallSynthetic& data() {
    static SmallSynthetic d;
    return d;
}

FitResult fit(ModelShape shape, int iterations = 60) {
    FitOptions o;
    o.shape = shape;
    o.iterations = iterations;
    return fit_store(data().ctx, *data().store, o);
}

TEST(Fitter, FitsCoarseToFineAndWritesAReadableModel) {
    const FitResult r = fit({8, 3, Reparam::optimal});
    ASSERT_EQ(r.levels.size(), 4u);  // 1x1, 2x2, 4x4, 8x8, coarsest first
    EXPECT_EQ(r.levels.front().width, 1u);
    EXPECT_EQ(r.levels.back().width, 8u);
    for (const LevelReport& l : r.levels) {
        EXPECT_TRUE(std::isfinite(l.rms));
        EXPECT_GT(l.rms, 0.0);
        EXPECT_LT(l.rms, 0.1) << "level " << l.level;
        std::cout << "level " << l.level << ": RMS " << l.rms << ", " << l.mean_iterations << " iterations, " << l.seconds << " s\n";
        // Where the time went adds up to the level's time (the rest is what no device call took), and
        // the kernels, which do the work, took some of it.
        EXPECT_NEAR(l.stages.total(), l.seconds, 1e-6 + 1e-9 * l.seconds) << "level " << l.level;
        EXPECT_GT(l.stages.objective, 0.0) << "level " << l.level;
        EXPECT_GT(l.stages.gram, 0.0) << "level " << l.level;  // variable projection, the default
        EXPECT_GT(l.stages.uploads, 0.0) << "level " << l.level;
        EXPECT_GE(l.stages.other, 0.0);
    }
    const fs::path file = data().dir / "fit.btfm";
    write_model(file, r.model);
    const ModelFile m = read_model(file);
    ASSERT_EQ(m.levels.size(), 4u);
    EXPECT_EQ(m.levels[0].width, 8u);
    EXPECT_DOUBLE_EQ(m.levels[0].rms, r.levels.back().rms);
    EXPECT_EQ(m.source_key, data().store->key());
    EXPECT_EQ(data().ctx.validation_error_count(), 0u);

    // The model reproduces the level's data at its RMS: reconstruct one texel from the planes.
    const std::size_t P = m.shape.param_count();
    const auto params = planes_to_params(m.shape, m.levels[0].planes, 64);
    std::vector<float> texel(data().store->values_per_texel());
    data().store->read_texel(0, 3, 5, texel);
    const auto fitted = srbf_reconstruct(m.shape, std::span(params).subspan((5 * 8 + 3) * P, P),
                                         {data().store->sample_lights(), data().store->sample_views(), {}});
    double e = 0;
    for (std::size_t i = 0; i < fitted.size(); ++i) e += (fitted[i] - texel[i]) * (fitted[i] - texel[i]);
    EXPECT_LT(std::sqrt(e / double(fitted.size())), 3 * r.levels.back().rms);
}

// The ETA is the pace below the coarsest level (whose thousands of iterations for a texel or two once
// put "5h25m" on a 90-second fit), shown once kEtaMinTexels texels there have been fitted.
TEST(Fitter, TheEtaWaitsForAPaceBelowTheCoarsestLevel) {
    EXPECT_EQ(eta_seconds(32, 64, 128), 64);
    EXPECT_EQ(eta_seconds(32, kEtaMinTexels - 1, 128), -1);
    EXPECT_EQ(eta_seconds(0, 100, 0), 0);

    test::SyntheticFit d("corduroy", 16, 9, 8);  // 16x16 in tiles of 8: 1x1, 2x2, 4x4, 8x8, then 4 tiles
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.iterations = 3, o.subsample_iterations = 2, o.coarsest_iterations = 40;
    std::map<uint32_t, std::pair<int, int>> shown;  // per level: progress calls with and without an ETA
    fit_store(d.ctx, *d.store, o, [&](const FitProgress& p) {
        (p.eta >= 0 ? shown[p.level].first : shown[p.level].second) += 1;
        return CallbackReturn::proceed;
    });
    for (uint32_t level = 1; level <= 4; ++level)  // 4 + 16 + 64 texels: under 64 until level 1 is done
        EXPECT_EQ(shown[level].first, 0) << "level " << level << ": no pace yet";
    EXPECT_EQ(shown[0].second, 0) << "level 0: 84 texels below the coarsest fitted, every call has an ETA";
    EXPECT_GT(shown[0].first, 0);
}

TEST(Fitter, OptimalKeepsUpWithHalfwayAndThreeModesBeatOne) {
    test::expect_optimal_keeps_up_with_halfway_and_beats_one_mode(data().ctx, *data().store, "corduroy", 1.3);
}

// The other presets, each on its own 8x8 rendering.
class PresetFit : public ::testing::TestWithParam<std::string> {};
TEST_P(PresetFit, OptimalKeepsUpWithHalfwayAndThreeModesBeatOne) {
    const test::SyntheticFit d(GetParam(), 8, 4);
    test::expect_optimal_keeps_up_with_halfway_and_beats_one_mode(d.ctx, *d.store, GetParam());
    EXPECT_EQ(d.ctx.validation_error_count(), 0u);
}
INSTANTIATE_TEST_SUITE_P(Synthetic, PresetFit, ::testing::Values("weave", "bumps", "brushed-metal"),
                         [](const auto& param_info) {
                             std::string name = param_info.param;
                             std::replace(name.begin(), name.end(), '-', '_');
                             return name;
                         });

TEST(Fitter, VariableProjectionKeepsTheSolvedAmplitudes) {
    FitOptions o;
    o.shape = {6, 2, Reparam::halfway};
    o.iterations = 30;
    o.variable_projection = true;
    const FitResult r = fit_store(data().ctx, *data().store, o);
    for (const LevelReport& l : r.levels) EXPECT_LT(l.rms, 0.1) << "level " << l.level;
    // The model's amplitudes are the least-squares ones for its nonlinear parameters.
    const ModelFile& m = r.model;
    const auto params = planes_to_params(m.shape, m.levels[0].planes, 64);
    const std::size_t P = m.shape.param_count();
    std::vector<float> texel(data().store->values_per_texel());
    data().store->read_texel(0, 2, 6, texel);
    std::vector<double> x(params.begin() + std::ptrdiff_t((6 * 8 + 2) * P), params.begin() + std::ptrdiff_t((6 * 8 + 3) * P));
    const std::vector<double> fitted = x;
    solve_amplitudes(m.shape, x, {data().store->sample_lights(), data().store->sample_views(), {}}, texel);
    for (uint32_t j = 0; j < m.shape.lobes; ++j)
        for (std::size_t c = 0; c < 3; ++c) {
            const std::size_t i = m.shape.lobe_offset(j) + c;
            EXPECT_NEAR(fitted[i], x[i], 1e-3 * (1 + std::abs(x[i]))) << "lobe " << j << " channel " << c;
        }
}

TEST(Fitter, TexelsAlreadyGoodEnoughCostOneEvaluationPerPhase) {
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.target_rms = 1.0;  // far above any texel's error: nothing is optimised
    o.angle_warmup = 0;  // one fit of each level (the default's probes would fit this 8x8 set thrice)
    const FitResult r = fit_store(data().ctx, *data().store, o);
    for (const LevelReport& l : r.levels) {
        const std::size_t texels = std::size_t{l.width} * l.height;
        EXPECT_EQ(l.terminations[std::size_t(Termination::target_reached)], texels) << "level " << l.level;
        EXPECT_EQ(l.evaluations, texels * (l.level == r.levels.front().level ? 1 : 2)) << "level " << l.level;
        EXPECT_EQ(l.mean_iterations, 0.0);
    }
}

TEST(Fitter, NegligibleLobesArePrunedFromTheModel) {
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.iterations = 5;
    o.subsample_iterations = 5;
    o.prune_rms = 0;  // keep every lobe
    const FitResult all = fit_store(data().ctx, *data().store, o);
    EXPECT_EQ(all.model.shape.lobes, 4u);
    EXPECT_TRUE(all.pruned_lobes.empty());
    o.prune_rms = 10;  // every lobe is "negligible": the largest one stays
    const FitResult one = fit_store(data().ctx, *data().store, o);
    ASSERT_EQ(one.model.shape.lobes, 1u);
    ASSERT_EQ(one.pruned_lobes.size(), 3u);
    EXPECT_GT(one.pruned_rms_bound, 0.0);
    std::vector<uint32_t> kept;
    for (uint32_t j = 0; j < 4; ++j)
        if (std::find(one.pruned_lobes.begin(), one.pruned_lobes.end(), j) == one.pruned_lobes.end()) kept.push_back(j);
    ASSERT_EQ(kept.size(), 1u);
    // The kept lobe's parameters are the full model's, moved into place.
    const std::size_t texels = 64;
    const auto full = planes_to_params(all.model.shape, all.model.levels[0].planes, texels);
    const auto pruned = planes_to_params(one.model.shape, one.model.levels[0].planes, texels);
    const auto expected = select_lobes(all.model.shape, full, texels, kept);
    ASSERT_EQ(pruned.size(), expected.size());
    for (std::size_t i = 0; i < pruned.size(); ++i) EXPECT_NEAR(pruned[i], expected[i], 1e-9 + 1e-6 * std::abs(expected[i])) << i;
    EXPECT_EQ(one.model.fit["pruned_lobes"].size(), 3u);
    EXPECT_THROW(select_lobes(all.model.shape, full, texels, std::vector<uint32_t>{2, 1}), Error);
}

TEST(Fitter, CoarsestIterationsBudgetTheCoarsestLevel) {
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.iterations = 5;
    o.subsample_iterations = 5;
    o.finest_level = 2;  // the 1x1 and 2x2 levels
    o.angle_warmup = 0;
    o.coarsest_iterations = 6;
    const FitResult short_root = fit_store(data().ctx, *data().store, o);
    EXPECT_LE(short_root.levels.front().mean_iterations, 6.0);
    o.coarsest_iterations = 300;
    const FitResult long_root = fit_store(data().ctx, *data().store, o);
    EXPECT_GT(long_root.levels.front().mean_iterations, 6.0);
    // The same path for the first 6 steps, then further descent.
    EXPECT_LT(long_root.levels.front().rms, short_root.levels.front().rms);
    EXPECT_EQ(long_root.chosen_angle_warmup, -1);  // given, not chosen
}

TEST(Fitter, AngleWarmupIsChosenPerTexelAndNoWorseThanAnyCandidate) {
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.iterations = 5;
    o.subsample_iterations = 5;
    o.coarsest_iterations = 120;
    o.holdout = 0.2;
    const FitResult chosen = fit_store(data().ctx, *data().store, o);
    const int candidates[] = {0, 60, 120};  // free at once, held for half the steps, held for all of them
    ASSERT_TRUE(std::ranges::find(candidates, chosen.chosen_angle_warmup) != std::end(candidates)) << chosen.chosen_angle_warmup;
    // Every level of the 8x8 set is a probe level (fewer than kProbeTexels texels finer), so each
    // texel of each level holds the best of the candidates' own fits: the level's RMS is at most
    // each candidate's, and strictly below the worst one's where they differ.
    ASSERT_GT(FitOptions::kProbeTexels, 16u);
    std::vector<FitResult> fixed;
    for (const int warmup : candidates) {
        FitOptions given = o;
        given.angle_warmup = warmup;
        fixed.push_back(fit_store(data().ctx, *data().store, given));
        EXPECT_EQ(fixed.back().chosen_angle_warmup, -1);  // given, not chosen
    }
    ASSERT_EQ(chosen.levels.size(), 4u);
    for (std::size_t l = 0; l < chosen.levels.size(); ++l) {
        double worst = 0;
        for (const FitResult& f : fixed) {
            ASSERT_EQ(f.levels.size(), chosen.levels.size());
            EXPECT_LE(chosen.levels[l].rms, f.levels[l].rms * (1 + 1e-12)) << "level " << chosen.levels[l].level;
            worst = std::max(worst, f.levels[l].rms);
        }
        if (l > 0) {
            EXPECT_LT(chosen.levels[l].rms, worst) << "level " << chosen.levels[l].level;
        }
        EXPECT_GT(chosen.levels[l].holdout_rms, 0.0);
    }
    // Deterministic: a second run gives the same model bit for bit (what a resumed or sharded fit,
    // which runs the probes again, relies on).
    const FitResult again = fit_store(data().ctx, *data().store, o);
    ASSERT_EQ(again.model.levels.size(), chosen.model.levels.size());
    for (std::size_t l = 0; l < again.model.levels.size(); ++l) EXPECT_EQ(again.model.levels[l].planes, chosen.model.levels[l].planes) << l;
    // Fixed angles: nothing to choose.
    o.shape.reparam = Reparam::halfway;
    EXPECT_EQ(fit_store(data().ctx, *data().store, o).chosen_angle_warmup, -1);
}

// A texel's random lobes: amplitudes 0.1-0.4, centres near the normal, bandwidths 2-10.
std::vector<SrbfLobe> random_lobes(const ModelShape& shape, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<SrbfLobe> out(shape.lobes);
    for (SrbfLobe& lobe : out) {
        lobe.amplitude = {0.1 + 0.3 * u(rng), 0.1 + 0.3 * u(rng), 0.1 + 0.3 * u(rng)};
        for (uint32_t k = 0; k < shape.modes; ++k) {
            lobe.centre[k] = glm::normalize(Vec3(u(rng) - 0.5, u(rng) - 0.5, 1.0));
            lobe.bandwidth[k] = 2 + 8 * u(rng);
        }
    }
    return out;
}

// The halfway guard on texels whose free angles went astray. Texel 0's data is rendered from a model
// with the halfway angles, texel 1's from one with other angles. Texel 0 is given its true lobes
// under bad angles (as a fit whose angles started badly ends): its halfway candidate is the truth,
// so the guard replaces it and its error drops to ~0. Texel 1 is given its own truth: its halfway
// candidate fits worse, so the guard leaves it bit for bit.
TEST(Fitter, HalfwayGuardReplacesTexelsWhoseAnglesWentAstray) {
    const ModelShape shape{3, 3, Reparam::optimal};
    const std::size_t P = shape.param_count();
    std::mt19937_64 rng(5);
    SrbfTexel halfway_truth, other_truth;
    for (uint32_t k = 0; k < shape.modes; ++k) halfway_truth.alpha[k] = start_alpha(Reparam::halfway, k);
    other_truth.alpha = {1.2, 0.5, -0.3};
    halfway_truth.lobes = random_lobes(shape, rng);
    other_truth.lobes = random_lobes(shape, rng);
    const SampleDirections samples{data().store->sample_lights(), data().store->sample_views(), {}};
    std::vector<float> texel_data;
    for (const SrbfTexel* truth : {&halfway_truth, &other_truth})
        for (const double v : srbf_reconstruct(shape, encode_params(shape, *truth), samples)) texel_data.push_back(float(v));

    SrbfObjectiveKernel kernel(data().ctx, shape, Precision::fp32);
    kernel.set_samples(samples);
    kernel.set_data(std::as_bytes(std::span(texel_data)), 2);
    DeviceTexelObjective device(kernel);
    DeviceVarProObjective projection(kernel);
    SrbfTexel astray = halfway_truth;
    astray.alpha = {2.0, -0.5, 1.9};
    std::vector<double> points = encode_params(shape, astray);
    const std::vector<double> truth1 = encode_params(shape, other_truth);
    points.insert(points.end(), truth1.begin(), truth1.end());
    const std::vector<uint32_t> problems{0, 1};
    projection.project(problems, points);  // the amplitudes that go with the bad angles
    std::vector<double> values(2), gradients(2 * P);
    device.evaluate(problems, points, values, gradients);
    const std::vector<double> before_points = points, before_values = values;
    ASSERT_GT(values[0], 100 * values[1]) << "the bad angles must fit badly for the test to mean anything";

    EXPECT_EQ(guard_halfway(shape, device, projection, problems, points, values), 1u);
    EXPECT_LT(values[0], 1e-3 * before_values[0]);
    for (uint32_t k = 0; k < shape.modes; ++k) EXPECT_NEAR(alpha_of(points[k]), start_alpha(Reparam::halfway, k), 1e-9) << k;
    EXPECT_TRUE(std::equal(points.begin() + std::ptrdiff_t(P), points.end(), before_points.begin() + std::ptrdiff_t(P)));
    EXPECT_EQ(values[1], before_values[1]);
    // The values it returns are the data term at the points it returns.
    std::vector<double> check(2);
    device.evaluate(problems, points, check, gradients);
    EXPECT_DOUBLE_EQ(check[0], values[0]);
    EXPECT_EQ(data().ctx.validation_error_count(), 0u);
}

// What a tile's fit does after its last L-BFGS round: the amplitudes and E_b at the final points.
// project_and_evaluate must give bit for bit what project() and an evaluation give, without a
// dispatch where the run's last round was at those points, and must compute what it cannot recall (a
// point moved, the kernel's data set again).
TEST(Fitter, TheLastRoundOfAVariableProjectionRunIsRecalledBitForBit) {
    const ModelShape shape{3, 3, Reparam::optimal};
    const std::size_t P = shape.param_count();
    std::mt19937_64 rng(11);
    const SampleDirections samples{data().store->sample_lights(), data().store->sample_views(), {}};
    std::vector<float> texel_data;
    std::vector<double> points;
    for (int texel = 0; texel < 2; ++texel) {
        SrbfTexel truth;
        truth.alpha = {0.9, 0.4, -0.2};
        truth.lobes = random_lobes(shape, rng);
        for (const double v : srbf_reconstruct(shape, encode_params(shape, truth), samples)) texel_data.push_back(float(v));
        for (SrbfLobe& lobe : truth.lobes) lobe.bandwidth[0] *= 1.5;  // a start off the truth
        const std::vector<double> start = encode_params(shape, truth);
        points.insert(points.end(), start.begin(), start.end());
    }
    SrbfObjectiveKernel kernel(data().ctx, shape, Precision::fp32);
    kernel.set_samples(samples);
    kernel.set_data(std::as_bytes(std::span(texel_data)), 2);
    DeviceVarProObjective varpro(kernel);
    DeviceTexelObjective device(kernel, Amplitudes::held);
    const std::vector<uint32_t> problems{0, 1};
    LbfgsOptions options;
    options.max_iterations = 5;
    options.free_parameters = varpro_free_mask(shape);
    minimize_batch(varpro, problems, points, options);

    // The reference: project, then evaluate.
    const auto reference = [&](std::vector<double> at, std::vector<double>& values) {
        varpro.project(problems, at);
        std::vector<double> gradients(at.size());
        values.assign(problems.size(), 0);
        device.evaluate(problems, at, values, gradients);
        return at;
    };
    std::vector<double> expected_values;
    const std::vector<double> expected = reference(points, expected_values);
    const auto dispatched = [&] { return kernel.call_seconds().gram + kernel.call_seconds().objective; };
    const double before = dispatched();
    std::vector<double> recalled = points, values(2);
    varpro.project_and_evaluate(problems, recalled, values);
    EXPECT_EQ(dispatched(), before) << "the run's last round was at these points: nothing to dispatch";
    EXPECT_EQ(recalled, expected);
    EXPECT_EQ(values, expected_values);
    EXPECT_NE(recalled, points) << "the solved amplitudes are written into the points";

    // Texel 1 moved: computed (a dispatch), texel 0 still recalled; both bit for bit.
    std::vector<double> moved = points;
    moved[P + shape.lobe_offset(1) + 6] += 0.01;  // texel 1, lobe 1, mode 0's centre
    std::vector<double> moved_values;
    const std::vector<double> moved_expected = reference(moved, moved_values);
    const double before_moved = dispatched();
    varpro.project_and_evaluate(problems, moved, values);
    EXPECT_GT(dispatched(), before_moved);
    EXPECT_EQ(moved, moved_expected);
    EXPECT_EQ(values, moved_values);

    // Other data under the same ids: nothing is recalled from before.
    std::vector<float> swapped(texel_data.begin() + std::ptrdiff_t(texel_data.size() / 2), texel_data.end());
    swapped.insert(swapped.end(), texel_data.begin(), texel_data.begin() + std::ptrdiff_t(texel_data.size() / 2));
    kernel.set_data(std::as_bytes(std::span(swapped)), 2);
    std::vector<double> swapped_values;
    const std::vector<double> swapped_expected = reference(points, swapped_values);
    std::vector<double> again = points;
    varpro.project_and_evaluate(problems, again, values);
    EXPECT_EQ(again, swapped_expected);
    EXPECT_EQ(values, swapped_values);
    EXPECT_NE(values, expected_values);
    EXPECT_EQ(data().ctx.validation_error_count(), 0u);
}

TEST(Fitter, CallbackStopsEarlyOrCancels) {
    FitOptions o;
    o.shape = {4, 2, Reparam::optimal};
    o.iterations = 20;
    o.angle_warmup = 0;  // levels fitted once, in order (the default's probes cover this 8x8 set)
    // Stop in the second level: the model holds the levels fitted so far.
    const FitResult stopped = fit_store(data().ctx, *data().store, o, [](const FitProgress& p) {
        return p.level_index == 1 && p.round == 3 ? CallbackReturn::stop : CallbackReturn::proceed;
    });
    EXPECT_EQ(stopped.levels.size(), 2u);
    EXPECT_EQ(stopped.model.levels.size(), 2u);
    EXPECT_EQ(stopped.model.levels[0].width, 2u);
    EXPECT_THROW(fit_store(data().ctx, *data().store, o, [](const FitProgress&) { return CallbackReturn::abort; }), Cancelled);
    FitOptions bad = o;
    bad.finest_level = 9;
    EXPECT_THROW(fit_store(data().ctx, *data().store, bad), Error);
}

}  // namespace
}  // namespace btf
