// The SRBF kernels on the Vulkan device against their double-precision CPU twins
// (srbf_objective, srbf_predict): every J in {1, 5, 20, 64}, K in 1..4 and reparameterization,
// fp16 and fp32 data, 6561-sample texels without float drift, degenerate directions, and the
// reconstruction.
#include "kernels/srbf_kernels.h"

#include <cmath>
#include <cstring>
#include <iostream>
#include <random>

#include <Imath/half.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "fit/em_start.h"
#include "test_support.h"

namespace btf {
namespace {

vk::Context& context() {
    static vk::Context ctx([] {
        vk::ContextOptions o;
        o.validation = true;
        return o;
    }());
    return ctx;
}

struct Batch {
    ModelShape shape;
    std::vector<Vec3> lights, views;
    std::vector<float> weights;
    std::vector<float> data;    // texel-major, what the kernel sees (half-rounded for fp16)
    std::vector<std::byte> raw;  // as uploaded
    std::vector<float> params;  // texel-major
    std::size_t texels = 0;
    SampleDirections samples() const { return {lights, views, weights}; }
};

Batch make_batch(const ModelShape& shape, Precision precision, std::size_t texels, std::size_t samples, uint64_t seed,
                 bool weighted, double data_scale = 1.0) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    std::normal_distribution<double> n(0, 1);
    Batch b;
    b.shape = shape;
    b.texels = texels;
    for (std::size_t s = 0; s < samples; ++s) {
        b.lights.push_back(direction_from_angles({80 * u(rng), 360 * u(rng)}));
        b.views.push_back(direction_from_angles({80 * u(rng), 360 * u(rng)}));
        if (weighted) b.weights.push_back(u(rng) < 0.1 ? 0.0f : float(2 * u(rng)));
    }
    for (std::size_t i = 0; i < texels * samples * 3; ++i) b.data.push_back(float(data_scale * u(rng)));
    if (precision == Precision::fp16) {
        std::vector<uint16_t> bits;
        for (float& v : b.data) {
            const Imath::half h(v);
            bits.push_back(h.bits());
            v = float(h);
        }
        b.raw.resize(bits.size() * 2);
        std::memcpy(b.raw.data(), bits.data(), b.raw.size());
    } else {
        b.raw.resize(b.data.size() * 4);
        std::memcpy(b.raw.data(), b.data.data(), b.raw.size());
    }
    for (std::size_t t = 0; t < texels; ++t) {
        auto p = default_params(shape);
        for (std::size_t i = 0; i < p.size(); ++i) b.params.push_back(float(p[i] + 0.5 * n(rng)));
        // Give the lobes amplitudes that make the prediction comparable to the data.
        for (uint32_t j = 0; j < shape.lobes; ++j)
            for (int c = 0; c < 3; ++c) b.params[t * p.size() + shape.lobe_offset(j) + std::size_t(c)] = float(data_scale * u(rng) / std::sqrt(double(shape.lobes)));
    }
    return b;
}

struct Comparison {
    double objective = 0;  // worst relative error of E_b
    double gradient = 0;   // worst error of a gradient entry, relative to its texel's gradient norm
};

// Runs the kernel on every texel of the batch (in reverse slot order, to prove the slot -> texel
// indirection) and compares with the twin, evaluated in double on the same float inputs.
// With the amplitudes held, their entries must be exactly 0 and the rest still match.
Comparison compare(const Batch& b, Precision precision, ObjectiveLayout layout = ObjectiveLayout::automatic,
                   LanesSampleBlocks blocks = {}, Amplitudes amplitudes = Amplitudes::differentiated) {
    SrbfObjectiveKernel kernel(context(), b.shape, precision, layout, blocks);
    kernel.set_samples(b.samples());
    kernel.set_data(b.raw, b.texels);
    const std::size_t P = b.shape.param_count(), S = b.lights.size();
    std::vector<uint32_t> slots;
    std::vector<float> params;
    for (std::size_t i = 0; i < b.texels; ++i) {
        const std::size_t t = b.texels - 1 - i;
        slots.push_back(uint32_t(t));
        params.insert(params.end(), b.params.begin() + std::ptrdiff_t(t * P), b.params.begin() + std::ptrdiff_t((t + 1) * P));
    }
    std::vector<double> objective(b.texels);
    std::vector<float> gradient(b.texels * P);
    kernel.evaluate(slots, params, objective, gradient, amplitudes);
    std::vector<uint8_t> is_amplitude(P, 0);
    for (uint32_t j = 0; j < b.shape.lobes; ++j) std::fill_n(&is_amplitude[b.shape.lobe_offset(j)], 3, uint8_t(1));
    Comparison c;
    for (std::size_t i = 0; i < b.texels; ++i) {
        const std::vector<double> x(params.begin() + std::ptrdiff_t(i * P), params.begin() + std::ptrdiff_t((i + 1) * P));
        std::vector<double> g(P);
        const std::span<const float> data(b.data.data() + slots[i] * S * 3, S * 3);
        const double e = srbf_objective(b.shape, x, b.samples(), data, g);
        EXPECT_TRUE(std::isfinite(objective[i]));
        c.objective = std::max(c.objective, std::abs(objective[i] - e) / std::max(e, 1e-30));
        double norm = 0;
        for (double v : g) norm += v * v;
        norm = std::max(std::sqrt(norm), 1e-30);
        for (std::size_t p = 0; p < P; ++p) {
            EXPECT_TRUE(std::isfinite(gradient[i * P + p]));
            if (amplitudes == Amplitudes::held && is_amplitude[p]) {
                EXPECT_EQ(gradient[i * P + p], 0.0f) << "texel " << slots[i] << " parameter " << p;
                continue;
            }
            c.gradient = std::max(c.gradient, std::abs(double(gradient[i * P + p]) - g[p]) / norm);
        }
    }
    EXPECT_EQ(context().validation_error_count(), 0u);
    return c;
}

// Float against double on 200 samples: exponentials of lambda (psi.xi - 1) with lambda up to ~100
// amplify the dot product's rounding (~1e-7) about 100-fold.
constexpr double kObjectiveTolerance = 2e-5;
constexpr double kGradientTolerance = 2e-4;

TEST(SrbfKernels, ObjectiveAndGradientMatchTheCpuTwinForEveryShape) {
    // The device's default layout for every shape; the other layout for every (J, K).
    double worst_e = 0, worst_g = 0;
    const ObjectiveLayout other =
        resolve_layout(context(), ObjectiveLayout::automatic) == ObjectiveLayout::lanes ? ObjectiveLayout::chunks : ObjectiveLayout::lanes;
    for (uint32_t J : {1u, 5u, 20u, 64u})
        for (uint32_t K : {1u, 2u, 3u, 4u})
            for (Reparam r : {Reparam::optimal, Reparam::halfway, Reparam::mirror}) {
                const ModelShape shape{J, K, r};
                const Precision precision = (J + K) % 2 ? Precision::fp16 : Precision::fp32;
                const Batch b = make_batch(shape, precision, 3, 200, J * 10 + K, /*weighted=*/K % 2 == 1);
                std::vector<ObjectiveLayout> layouts{ObjectiveLayout::automatic};
                if (r == Reparam(K % 3)) layouts.push_back(other);
                for (ObjectiveLayout layout : layouts) {
                    const Comparison c = compare(b, precision, layout);
                    const std::string where = cat(shape.describe(), layout == ObjectiveLayout::automatic ? "" : " (other layout)");
                    EXPECT_LT(c.objective, kObjectiveTolerance) << where;
                    EXPECT_LT(c.gradient, kGradientTolerance) << where;
                    worst_e = std::max(worst_e, c.objective);
                    worst_g = std::max(worst_g, c.gradient);
                }
            }
    std::cout << "worst relative error over 48 shapes and 16 of the other layout: objective " << worst_e << ", gradient "
              << worst_g << "\n";
}

TEST(SrbfKernels, HeldAmplitudesLeaveTheirEntriesOutAndTheRestMatches) {
    // What variable projection evaluates: the fit's default shape in the lanes layout, and a small
    // shape of the other variant family in both layouts (each new variant costs a compilation).
    for (const auto& [shape, layout] : {std::pair{ModelShape{20, 3, Reparam::optimal}, ObjectiveLayout::lanes},
                                        std::pair{ModelShape{5, 2, Reparam::mirror}, ObjectiveLayout::lanes},
                                        std::pair{ModelShape{5, 2, Reparam::mirror}, ObjectiveLayout::chunks}}) {
        const Batch b = make_batch(shape, Precision::fp16, 3, 300, shape.lobes, /*weighted=*/true);
        const Comparison c = compare(b, Precision::fp16, layout, {}, Amplitudes::held);
        const std::string where = cat(shape.describe(), layout == ObjectiveLayout::lanes ? " lanes" : " chunks");
        EXPECT_LT(c.objective, kObjectiveTolerance) << where;
        EXPECT_LT(c.gradient, kGradientTolerance) << where;
    }
}

TEST(SrbfKernels, SixThousandSampleSumsDoNotDrift) {
    // A full Bonn texel: 6561 samples. No float sum in either layout runs over more than a bounded
    // chain of terms: chunks sums 64-sample chunks (Kahan across chunks, a tree across 64 threads),
    // lanes has each of 8 lanes sum 821 samples, then a tree. A plain sequential float sum of the
    // same terms is shown beside them.
    const ModelShape shape{20, 3, Reparam::optimal};
    for (Precision precision : {Precision::fp32, Precision::fp16}) {
        Batch b = make_batch(shape, precision, 2, 81 * 81, 7, false);
        const DirectionSet bonn = DirectionSet::bonn81();
        for (std::size_t v = 0; v < 81; ++v)
            for (std::size_t l = 0; l < 81; ++l) {
                b.lights[v * 81 + l] = bonn[l];
                b.views[v * 81 + l] = bonn[v];
            }
        // The same squared residuals summed naively in float, for scale.
        const std::size_t P = shape.param_count();
        const std::vector<double> x(b.params.begin(), b.params.begin() + std::ptrdiff_t(P));
        const auto prediction = srbf_reconstruct(shape, x, b.samples());
        float naive = 0;
        double exact = 0;
        for (std::size_t i = 0; i < prediction.size(); ++i) {
            const double r = double(b.data[i]) - prediction[i];
            naive += float(r * r);
            exact += r * r;
        }
        const double naive_error = std::abs(double(naive) - exact) / exact;
        const double eps = std::ldexp(1.0, -24);
        for (const auto& [layout, chain] : {std::pair{ObjectiveLayout::chunks, 64.0 + 103.0}, std::pair{ObjectiveLayout::lanes, 821.0 + 3.0}}) {
            const Comparison c = compare(b, precision, layout);
            std::cout << precision_name(precision) << (layout == ObjectiveLayout::lanes ? " lanes" : " chunks")
                      << ": objective relative error " << c.objective << " (bound " << 2 * chain * eps
                      << "; naive sequential float sum of the same terms: " << naive_error << "), gradient " << c.gradient << "\n";
            // Bound: 2 * chain * 2^-24 for the sums, plus the terms' own float rounding.
            EXPECT_LT(c.objective, 2 * chain * eps + 1e-5);
            EXPECT_LT(c.gradient, kGradientTolerance);
        }
    }
}

TEST(SrbfKernels, DegenerateDirectionsAndBoundsStayFiniteAndMatch) {
    const ModelShape shape{5, 3, Reparam::optimal};
    const std::size_t P = shape.param_count();
    Batch b = make_batch(shape, Precision::fp32, 4, 64, 3, false);
    b.lights[1] = b.views[1] = {0, 0, 1};  // wi = wo
    b.lights[2] = direction_from_angles({89.9, 10});
    b.views[2] = direction_from_angles({89.9, 190});
    for (uint32_t k = 0; k < 3; ++k) {
        b.params[0 * P + k] = 30.0f;   // texel 0: alpha at its upper bound (nearest b = -a)
        b.params[1 * P + k] = -30.0f;  // texel 1: at its lower bound
    }
    for (uint32_t j = 0; j < 5; ++j)
        for (uint32_t k = 0; k < 3; ++k) {
            b.params[2 * P + SRBF_S_OFFSET(3, j, k)] = 40.0f;   // texel 2: lambda at its upper bound
            b.params[3 * P + SRBF_S_OFFSET(3, j, k)] = -40.0f;  // texel 3: at its lower bound
        }
    const Comparison c = compare(b, Precision::fp32);
    EXPECT_LT(c.objective, 1e-4);
    EXPECT_LT(c.gradient, 1e-3);

    // Opposite grazing directions with a = b: a wi + b wo vanishes. There dpsi/dv ~ 1/sqrt(eps), so
    // float and double agree only on the objective; the gradient must stay finite (compare checks).
    Batch grazing = make_batch(shape, Precision::fp32, 1, 64, 4, false);
    grazing.lights[0] = {1, 0, 0};
    grazing.views[0] = {-1, 0, 0};
    for (uint32_t k = 0; k < 3; ++k) grazing.params[k] = float(u_of_alpha(M_PI / 4));
    EXPECT_LT(compare(grazing, Precision::fp32).objective, 1e-4);
}

TEST(SrbfKernels, HundredThousandExtremePointsGiveNoNanOrInf) {
    // The CPU twin's stress test (srbf_model_test) on the device: 10^5 texels of random parameters
    // with the extremes an optimiser can reach, on samples that include the degenerate pairs.
    const ModelShape shape{3, 3, Reparam::optimal};
    const std::size_t P = shape.param_count(), texels = 100000;
    Batch b = make_batch(shape, Precision::fp32, 1, 16, 9, false);
    b.lights[0] = {1, 0, 0};
    b.views[0] = {-1, 0, 0};
    b.lights[1] = b.views[1] = {0, 0, 1};
    b.data[5] = 1e4f;
    std::mt19937_64 rng(17);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<float> params(texels * P);
    for (float& v : params) {
        const double pick = u(rng);
        v = float(pick < 0.05 ? (u(rng) < 0.5 ? -1.0 : 1.0) * 1e6 : pick < 0.1 ? 1e-30 : (u(rng) - 0.5) * 60);
    }
    for (ObjectiveLayout layout : {ObjectiveLayout::lanes, ObjectiveLayout::chunks}) {
        SrbfObjectiveKernel kernel(context(), shape, Precision::fp32, layout);
        kernel.set_samples(b.samples());
        kernel.set_data(b.raw, 1);
        const std::vector<uint32_t> slots(texels, 0u);
        std::vector<double> objective(texels);
        std::vector<float> gradient(texels * P);
        kernel.evaluate(slots, params, objective, gradient);
        std::size_t bad = 0;
        for (double e : objective) bad += !std::isfinite(e);
        for (float g : gradient) bad += !std::isfinite(g);
        EXPECT_EQ(bad, 0u) << (layout == ObjectiveLayout::lanes ? "lanes" : "chunks");
    }
    EXPECT_EQ(context().validation_error_count(), 0u);
}

TEST(SrbfKernels, ReconstructionMatchesTheTwinAndClamps) {
    for (Reparam r : {Reparam::optimal, Reparam::mirror})
        for (uint32_t K : {1u, 3u, 4u}) {
            const ModelShape shape{7, K, r};
            Batch b = make_batch(shape, Precision::fp32, 5, 30, K, false);
            // Negative lobes, so that clamping has something to do.
            for (std::size_t i = 0; i < b.params.size(); i += 11) b.params[i] = -std::abs(b.params[i]) * 4;
            SrbfReconstructKernel kernel(context(), shape);
            const auto raw = kernel.run(b.params, 5, b.lights, b.views, false);
            const auto clamped = kernel.run(b.params, 5, b.lights, b.views, true);
            const std::size_t P = shape.param_count();
            std::size_t negative = 0;
            for (std::size_t p = 0; p < b.lights.size(); ++p)
                for (std::size_t t = 0; t < 5; ++t) {
                    std::vector<double> x(b.params.begin() + std::ptrdiff_t(t * P), b.params.begin() + std::ptrdiff_t((t + 1) * P));
                    const auto rgb = srbf_predict(shape, x.data(), b.lights[p], b.views[p]);
                    for (std::size_t c = 0; c < 3; ++c) {
                        const float v = raw[(p * 5 + t) * 3 + c];
                        EXPECT_NEAR(v, rgb[c], 1e-4 * (1 + std::abs(rgb[c]))) << shape.describe();
                        EXPECT_EQ(clamped[(p * 5 + t) * 3 + c], std::max(v, 0.0f));
                        negative += v < 0;
                    }
                }
            EXPECT_GT(negative, 0u) << "the test should exercise clamping";
        }
    EXPECT_EQ(context().validation_error_count(), 0u);
}

// The Gram kernel on every texel of the batch (slots in another order) against its twin srbf_gram: the
// worst entry's error relative to its texel's largest entry.
double gram_error(const Batch& b, Precision precision, LanesSampleBlocks blocks = {}) {
    const ModelShape& shape = b.shape;
    const uint32_t J = shape.lobes;
    SrbfObjectiveKernel kernel(context(), shape, precision, ObjectiveLayout::automatic, blocks);
    kernel.set_samples(b.samples());
    kernel.set_data(b.raw, b.texels);
    std::vector<uint32_t> slots;
    for (std::size_t i = 0; i < b.texels; ++i) slots.push_back(uint32_t((i + 2) % b.texels));
    const std::size_t P = shape.param_count(), G = kernel.gram_size(), S = b.lights.size();
    std::vector<float> params;
    for (uint32_t t : slots) params.insert(params.end(), b.params.begin() + std::ptrdiff_t(t * P), b.params.begin() + std::ptrdiff_t((t + 1) * P));
    std::vector<float> out(slots.size() * G);
    kernel.gram(slots, params, out);
    double worst = 0;
    for (std::size_t i = 0; i < slots.size(); ++i) {
        const std::vector<double> x(params.begin() + std::ptrdiff_t(i * P), params.begin() + std::ptrdiff_t((i + 1) * P));
        const auto twin = srbf_gram(shape, x, b.samples(), std::span(b.data).subspan(slots[i] * S * 3, S * 3));
        double scale = 0;
        for (double v : twin.A) scale = std::max(scale, std::abs(v));
        for (double v : twin.B) scale = std::max(scale, std::abs(v));
        double err = 0;
        for (std::size_t j = 0; j < J; ++j) {
            for (std::size_t l = 0; l <= j; ++l) err = std::max(err, std::abs(out[i * G + j * (j + 1) / 2 + l] - twin.A[j * J + l]));
            for (std::size_t c = 0; c < 3; ++c)
                err = std::max(err, std::abs(out[i * G + J * (J + 1) / 2 + j * 3 + c] - twin.B[j * 3 + c]));
        }
        worst = std::max(worst, err / std::max(scale, 1e-30));
    }
    EXPECT_EQ(context().validation_error_count(), 0u);
    return worst;
}

// As for the objective: float exponents lambda (psi.xi - 1) carry ~lambda * 1e-7 of absolute error, so
// the Gram's relative error grows with the bandwidths (up to ~100 here).
constexpr double kGramTolerance = 5e-5;

TEST(SrbfKernels, GramKernelMatchesItsTwin) {
    double worst = 0;
    for (uint32_t J : {1u, 5u, 20u, 64u})
        for (uint32_t K : {1u, 3u}) {
            const ModelShape shape{J, K, K == 3 ? Reparam::mirror : Reparam::optimal};
            const Precision precision = J % 2 ? Precision::fp16 : Precision::fp32;
            const double err = gram_error(make_batch(shape, precision, 3, 150, J + K, /*weighted=*/J == 5), precision);
            EXPECT_LT(err, kGramTolerance) << shape.describe();
            worst = std::max(worst, err);
        }
    std::cout << "Gram kernel: worst error " << worst << " of the largest entry\n";
}

// Every sample block the lanes kernels take gives the twin's results, on a sample count that no
// block's step (8 lanes x block) divides, so that the last step's lanes past the end are exercised;
// a block outside 1..8 is an error that says so.
TEST(SrbfKernels, EverySampleBlockMatchesTheTwin) {
    if (resolve_layout(context(), ObjectiveLayout::automatic) != ObjectiveLayout::lanes)
        GTEST_SKIP() << "the sample blocks are the lanes layout's; this device's default is chunks";
    // J = 5: the driver compiles a pipeline per block, and its time grows with the unrolled lobes.
    const ModelShape shape{5, 3, Reparam::optimal};
    const Batch b = make_batch(shape, Precision::fp16, 3, 203, 7, /*weighted=*/true);
    for (uint32_t block : {1u, 2u, 3u, LanesSampleBlocks::kMax}) {
        const LanesSampleBlocks blocks{block, block};
        const Comparison c = compare(b, Precision::fp16, ObjectiveLayout::lanes, blocks);
        EXPECT_LT(c.objective, kObjectiveTolerance) << "block " << block;
        EXPECT_LT(c.gradient, kGradientTolerance) << "block " << block;
        EXPECT_LT(gram_error(b, Precision::fp16, blocks), kGramTolerance) << "block " << block;
    }
    EXPECT_THAT(test::error_of([&] { SrbfObjectiveKernel(context(), shape, Precision::fp16, ObjectiveLayout::lanes, {9, 2}); }),
                ::testing::HasSubstr("a sample block of 9 (the lanes kernels take 1 to 8"));
    EXPECT_THAT(test::error_of([&] { SrbfObjectiveKernel(context(), shape, Precision::fp16, ObjectiveLayout::lanes, {2, 0}); }),
                ::testing::HasSubstr("a sample block of 0 (the lanes kernels take 1 to 8"));
}

TEST(SrbfKernels, BadArgumentsAreErrors) {
    const ModelShape shape{2, 2, Reparam::optimal};
    SrbfObjectiveKernel kernel(context(), shape, Precision::fp32);
    std::vector<double> e(1);
    std::vector<float> g(shape.param_count()), p(shape.param_count());
    const std::vector<uint32_t> slots{0};
    EXPECT_NE(test::error_of([&] { kernel.evaluate(slots, p, e, g); }).find("set_data must come before"), std::string::npos);
    const std::vector<Vec3> dirs{{0, 0, 1}, {0, 0, 1}};
    EXPECT_NE(test::error_of([&] { kernel.set_data(std::vector<std::byte>(4), 1); }).find("set_samples must come"), std::string::npos);
    kernel.set_samples({dirs, dirs, {}});
    EXPECT_NE(test::error_of([&] { kernel.set_data(std::vector<std::byte>(5), 1); }).find("24 data bytes" ) == std::string::npos &&
                  test::error_of([&] { kernel.set_data(std::vector<std::byte>(5), 1); }).find("need 24"), std::string::npos);
    kernel.set_data(std::vector<std::byte>(24), 1);
    const std::vector<uint32_t> bad_slots{3};
    EXPECT_NE(test::error_of([&] { kernel.evaluate(bad_slots, p, e, g); }).find("names texel 3 of 1"), std::string::npos);
    const std::vector<float> bad_weights{1.0f, -1.0f};
    EXPECT_NE(test::error_of([&] { kernel.set_samples({dirs, dirs, bad_weights}); }).find("weight of sample 1"), std::string::npos);
    EXPECT_NE(test::error_of([&] { SrbfObjectiveKernel(context(), ModelShape{65, 3, Reparam::optimal}, Precision::fp32); })
                  .find("lobes (J) must be 1..64"), std::string::npos);
}

}  // namespace
}  // namespace btf
