// shaders/texel_sse.comp against its double-precision CPU twin (compute/kernels/texel_error.h), and both
// against sums worked out by hand.
#include "kernels/texel_error.h"

#include <cmath>
#include <iostream>
#include <limits>
#include <string>

#include <Imath/half.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_support.h"

namespace btf {
namespace {

using ::testing::HasSubstr;

vk::ContextOptions validated() {
    vk::ContextOptions options;
    options.validation = true;
    return options;
}

std::vector<uint16_t> to_half_bits(std::span<const float> values) {
    std::vector<uint16_t> bits;
    for (const float v : values) bits.push_back(Imath::half(v).bits());
    return bits;
}

// Two texels of two samples with two channels each, sums worked out by hand:
//   unweighted:            t0 = 1 + 4 + 9 + 16 = 30,            t1 = 1 + 1 + 1 + 1 = 4
//   weights (2, 0.5):      t0 = 2 (1 + 4) + 0.5 (9 + 16) = 22.5, t1 = 2 (1 + 1) + 0.5 (1 + 1) = 5
//   RMS: sqrt(34 / 8); weighted sqrt(27.5 / (2 texels * 2 channels * 2.5))
struct HandExample {
    std::vector<float> data = {1, 2, 3, 4, 0, 0, 0, 0};
    std::vector<float> recon = {0, 0, 0, 0, 1, 1, 1, 1};
    std::vector<float> weights = {2, 0.5f};
    static constexpr std::size_t texels = 2, values_per_texel = 4;
    static constexpr uint32_t channels = 2;
};

TEST(TexelErrorReference, MatchesHandComputedSums) {
    const HandExample h;
    EXPECT_EQ(texel_sse_reference(h.data, h.recon, {}, h.texels, h.values_per_texel, h.channels), (std::vector<double>{30, 4}));
    const auto weighted = texel_sse_reference(h.data, h.recon, h.weights, h.texels, h.values_per_texel, h.channels);
    EXPECT_EQ(weighted, (std::vector<double>{22.5, 5}));
    EXPECT_DOUBLE_EQ(texel_rms(std::vector<double>{30, 4}, {}, h.values_per_texel, h.channels), std::sqrt(34.0 / 8));
    EXPECT_DOUBLE_EQ(texel_rms(weighted, h.weights, h.values_per_texel, h.channels), std::sqrt(27.5 / 10));
}

class TexelErrorGpuHand : public ::testing::TestWithParam<Precision> {};

TEST_P(TexelErrorGpuHand, MatchesHandComputedSums) {
    vk::Context ctx(validated());
    TexelErrorKernel kernel(ctx, GetParam());
    EXPECT_EQ(kernel.precision(), GetParam());
    const HandExample h;
    auto run = [&](std::span<const float> weights) {
        if (GetParam() == Precision::fp16)
            return kernel.run(to_half_bits(h.data), h.recon, weights, h.texels, h.values_per_texel, h.channels);
        return kernel.run(h.data, h.recon, weights, h.texels, h.values_per_texel, h.channels);
    };
    const auto plain = run({});  // every value is exact in half and float, so are the sums
    EXPECT_EQ(plain.sse, (std::vector<double>{30, 4}));
    EXPECT_EQ(plain.total, 34);
    EXPECT_DOUBLE_EQ(plain.rms, std::sqrt(34.0 / 8));
    const auto weighted = run(h.weights);
    EXPECT_EQ(weighted.sse, (std::vector<double>{22.5, 5}));
    EXPECT_DOUBLE_EQ(weighted.rms, std::sqrt(27.5 / 10));
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

INSTANTIATE_TEST_SUITE_P(Precisions, TexelErrorGpuHand, ::testing::Values(Precision::fp16, Precision::fp32),
                         [](const auto& p) { return std::string(precision_name(p.param)); });

struct Case {
    Precision precision;
    bool weighted;
    std::size_t texels;
    std::size_t values_per_texel;
    uint32_t channels;
};

std::string case_name(const ::testing::TestParamInfo<Case>& info) {
    const Case& c = info.param;
    return std::string(precision_name(c.precision)) + (c.weighted ? "_weighted_" : "_plain_") + std::to_string(c.texels) +
           "x" + std::to_string(c.values_per_texel) + "c" + std::to_string(c.channels);
}

class TexelErrorGpu : public ::testing::TestWithParam<Case> {};

TEST_P(TexelErrorGpu, MatchesTheCpuTwin) {
    const Case& c = GetParam();
    vk::Context ctx(validated());
    const auto check = check_texel_error_kernel(ctx, c.precision, c.texels, c.values_per_texel, c.channels, c.weighted);
    const auto& cmp = check.comparison;
    std::cout << "max relative error " << cmp.max_texel_relative_error << " (texel " << cmp.worst_texel << "), total "
              << cmp.total_relative_error << ", tolerance " << check.tolerance << ", device "
              << check.device_ms.value_or(-1) << " ms\n";
    EXPECT_LE(cmp.max_texel_relative_error, check.tolerance) << "worst at texel " << cmp.worst_texel;
    EXPECT_LE(cmp.total_relative_error, check.tolerance);
    EXPECT_TRUE(check.passed());
    EXPECT_NEAR(check.rms, check.reference_rms, check.tolerance * check.reference_rms);
    EXPECT_GT(check.reference_rms, 0.0);
    EXPECT_EQ(check.device_ms.has_value(), ctx.timestamp_valid_bits() > 0);
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(TexelErrorTolerance, GrowsWithTheSequentialChain) {
    EXPECT_NEAR(texel_sse_tolerance(243), 44 * std::ldexp(1.0, -24), 1e-15);  // (1 + 8 + 2) roundings, x4
    EXPECT_LT(texel_sse_tolerance(243), texel_sse_tolerance(19683));          // a whole Bonn texel: 81 x 81 x 3
    EXPECT_LT(texel_sse_tolerance(19683), 1e-4);
}

INSTANTIATE_TEST_SUITE_P(
    Shapes, TexelErrorGpu,
    ::testing::Values(
        // Bonn-like: 81 samples x 3 channels, not a multiple of the 256-wide workgroup.
        Case{Precision::fp32, false, 1000, 243, 3}, Case{Precision::fp32, true, 1000, 243, 3},
        Case{Precision::fp16, false, 1000, 243, 3}, Case{Precision::fp16, true, 1000, 243, 3},
        // Several strided passes per invocation, one past a multiple of the workgroup.
        Case{Precision::fp32, true, 200, 1000, 4}, Case{Precision::fp16, true, 200, 1000, 4},
        Case{Precision::fp32, false, 100, 257, 1}, Case{Precision::fp16, true, 100, 513, 1},
        // An odd number of half values: the last packed word is half padding.
        Case{Precision::fp16, true, 3, 5, 1}, Case{Precision::fp16, false, 1, 1, 1},
        // More texels than the 65535 workgroups of one row: the 2-D grid.
        Case{Precision::fp32, true, 70000, 6, 3}, Case{Precision::fp16, true, 70000, 6, 3},
        Case{Precision::fp32, false, 140000, 2, 1}),
    case_name);

TEST(TexelErrorGpuGrid, EveryTexelOfATwoDimensionalGridIsItsOwn) {
    // One value per texel, recon - data = t mod 1024: sse[t] = (t mod 1024)^2 exactly, so a texel
    // read or written at another's index shows, in the second row of workgroups as in the first.
    vk::Context ctx(validated());
    TexelErrorKernel kernel(ctx, Precision::fp32);
    const std::size_t texels = 70001;
    std::vector<float> data(texels, 0.0f), recon(texels);
    for (std::size_t t = 0; t < texels; ++t) recon[t] = static_cast<float>(t % 1024);
    const auto result = kernel.run(data, recon, {}, texels, 1, 1);
    for (std::size_t t = 0; t < texels; ++t) {
        const double k = static_cast<double>(t % 1024);
        ASSERT_EQ(result.sse[t], k * k) << "texel " << t;
    }
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(TexelErrorArguments, AreCheckedByTheTwinAndTheKernel) {
    vk::Context ctx(validated());
    TexelErrorKernel fp32(ctx, Precision::fp32);
    TexelErrorKernel fp16(ctx, Precision::fp16);
    const std::vector<float> six(6, 1.0f), five(5, 1.0f);
    const std::vector<uint16_t> six_half(6), five_half(5);
    const std::vector<float> two_weights = {1, 1}, three_weights = {1, 1, 1};

    // Each call, to the twin and both kernels, with the fragment its error must contain.
    auto expect = [&](const std::string& fragment, std::span<const float> data, std::span<const uint16_t> half,
                      std::span<const float> recon, std::span<const float> weights, std::size_t texels,
                      std::size_t values_per_texel, uint32_t channels) {
        EXPECT_THAT(test::error_of([&] { texel_sse_reference(data, recon, weights, texels, values_per_texel, channels); }),
                    HasSubstr(fragment));
        EXPECT_THAT(test::error_of([&] { fp32.run(data, recon, weights, texels, values_per_texel, channels); }), HasSubstr(fragment));
        EXPECT_THAT(test::error_of([&] { fp16.run(half, recon, weights, texels, values_per_texel, channels); }), HasSubstr(fragment));
    };
    expect("data holds 5 values; 2 texels x 3 values need 6", five, five_half, six, {}, 2, 3, 1);
    expect("recon holds 5 values", six, six_half, five, {}, 2, 3, 1);
    expect("3 weights given; 2 (one per sample) or none", six, six_half, six, three_weights, 3, 2, 1);
    expect("values_per_texel 3 is not a multiple of channels 2", six, six_half, six, {}, 2, 3, 2);
    expect("channels is 0", six, six_half, six, {}, 2, 3, 0);
    expect("values_per_texel is 0", six, six_half, six, {}, 2, 0, 1);
    expect("texel_count is 0", six, six_half, six, {}, 0, 3, 1);
    expect("more than the shader's 32-bit indices reach", six, six_half, six, {}, std::size_t{1} << 31, 2, 1);
    const std::vector<float> negative = {1, -1}, not_finite = {1, std::numeric_limits<float>::quiet_NaN()};
    expect("weight 1 is -1", six, six_half, six, negative, 3, 2, 1);
    expect("weight 1 is nan", six, six_half, six, not_finite, 3, 2, 1);

    EXPECT_THAT(test::error_of([&] { fp16.run(six, six, {}, 2, 3, 1); }), HasSubstr("float data given to an fp16 kernel"));
    EXPECT_THAT(test::error_of([&] { fp32.run(six_half, six, {}, 2, 3, 1); }), HasSubstr("half data given to an fp32 kernel"));
    const std::vector<float> zero_weights = {0, 0};
    EXPECT_THAT(test::error_of([&] { texel_rms(std::vector<double>{0, 0}, zero_weights, 2, 1); }), HasSubstr("weights sum to 0"));
    EXPECT_EQ(ctx.validation_error_count(), 0u);
}

TEST(TexelErrorCompare, ReportsTheWorstTexel) {
    const std::vector<double> reference = {1, 2, 0, 4};
    const auto c = compare_texel_sse(std::vector<double>{1, 2.2, 0.001, 4}, reference);
    EXPECT_NEAR(c.max_texel_relative_error, 0.1, 1e-12);
    EXPECT_EQ(c.worst_texel, 1u);
    EXPECT_NEAR(c.total_relative_error, 0.201 / 7, 1e-12);
    EXPECT_THAT(test::error_of([&] { compare_texel_sse(std::vector<double>{1}, reference); }), HasSubstr("1 sums against 4"));
}

}  // namespace
}  // namespace btf
