#include "kernels/texel_error.h"

#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include <Imath/half.h>

namespace btf {

namespace {

// The shader's push-constant block (shaders/texel_sse.comp, Params), member for member.
struct TexelSsePush {
    uint32_t texel_count;
    uint32_t values_per_texel;
    uint32_t channels;
    uint32_t use_weights;
    uint32_t texels_per_row;
};
static_assert(sizeof(TexelSsePush) == 20);

void check_weights(std::span<const float> weights, std::size_t values_per_texel, uint32_t channels) {
    require(values_per_texel >= 1, "texel_sse: values_per_texel is 0");
    require(channels >= 1, "texel_sse: channels is 0");
    require(values_per_texel % channels == 0, "texel_sse: values_per_texel ", values_per_texel,
            " is not a multiple of channels ", channels);
    const std::size_t samples = values_per_texel / channels;
    require(weights.empty() || weights.size() == samples, "texel_sse: ", weights.size(), " weights given; ", samples,
            " (one per sample) or none are needed");
    for (std::size_t i = 0; i < weights.size(); ++i)
        require(std::isfinite(weights[i]) && weights[i] >= 0, "texel_sse: weight ", i, " is ", weights[i],
                " (weights are finite and non-negative)");
}

void check_arguments(std::size_t data_size, std::size_t recon_size, std::span<const float> weights,
                     std::size_t texel_count, std::size_t values_per_texel, uint32_t channels) {
    check_weights(weights, values_per_texel, channels);
    require(texel_count >= 1, "texel_sse: texel_count is 0");
    constexpr std::size_t max_values = std::numeric_limits<uint32_t>::max();
    require(texel_count <= max_values / values_per_texel, "texel_sse: ", texel_count, " texels x ", values_per_texel,
            " values are more than the shader's 32-bit indices reach (2^32 - 1 values)");
    const std::size_t values = texel_count * values_per_texel;
    require(data_size == values, "texel_sse: data holds ", data_size, " values; ", texel_count, " texels x ",
            values_per_texel, " values need ", values);
    require(recon_size == values, "texel_sse: recon holds ", recon_size, " values; ", texel_count, " texels x ",
            values_per_texel, " values need ", values);
}

vk::ComputePipeline make_pipeline(const vk::Context& ctx, Precision precision) {
    const auto& limits = ctx.limits();
    require(kTexelSseWorkgroupSize <= limits.maxComputeWorkGroupInvocations &&
                kTexelSseWorkgroupSize <= limits.maxComputeWorkGroupSize[0],
            "texel_sse: the device runs at most ", limits.maxComputeWorkGroupInvocations,
            " invocations per workgroup; the shader needs ", kTexelSseWorkgroupSize);
    const char* variant = precision == Precision::fp16 ? "texel_sse_f16" : "texel_sse_f32";
    return vk::ComputePipeline::embedded(ctx, variant, 4, sizeof(TexelSsePush));
}

}  // namespace

std::vector<double> texel_sse_reference(std::span<const float> data, std::span<const float> recon,
                                        std::span<const float> weights, std::size_t texel_count,
                                        std::size_t values_per_texel, uint32_t channels) {
    check_arguments(data.size(), recon.size(), weights, texel_count, values_per_texel, channels);
    std::vector<double> sse(texel_count);
    for (std::size_t t = 0; t < texel_count; ++t) {
        const std::size_t base = t * values_per_texel;
        double sum = 0;
        for (std::size_t i = 0; i < values_per_texel; ++i) {
            const double r = static_cast<double>(data[base + i]) - static_cast<double>(recon[base + i]);
            const double w = weights.empty() ? 1.0 : static_cast<double>(weights[i / channels]);
            sum += w * r * r;
        }
        sse[t] = sum;
    }
    return sse;
}

double texel_rms(std::span<const double> sse, std::span<const float> weights, std::size_t values_per_texel,
                 uint32_t channels) {
    check_weights(weights, values_per_texel, channels);
    require(!sse.empty(), "texel_rms: no texels");
    // The weight of one texel's values: each sample's weight counts once per channel.
    const double weight_per_texel =
        weights.empty() ? static_cast<double>(values_per_texel)
                        : static_cast<double>(channels) * std::accumulate(weights.begin(), weights.end(), 0.0,
                                                                          [](double a, float w) { return a + static_cast<double>(w); });
    require(weight_per_texel > 0, "texel_rms: the weights sum to 0");
    const double total = std::accumulate(sse.begin(), sse.end(), 0.0);
    return std::sqrt(total / (static_cast<double>(sse.size()) * weight_per_texel));
}

TexelErrorKernel::TexelErrorKernel(const vk::Context& ctx, Precision data_precision)
    : ctx_(&ctx), precision_(data_precision), pipeline_(make_pipeline(ctx, data_precision)) {}

TexelErrorResult TexelErrorKernel::run(std::span<const float> data, std::span<const float> recon,
                                       std::span<const float> weights, std::size_t texel_count,
                                       std::size_t values_per_texel, uint32_t channels) {
    require(precision_ == Precision::fp32, "texel_sse: float data given to an ", precision_name(precision_), " kernel");
    check_arguments(data.size(), recon.size(), weights, texel_count, values_per_texel, channels);
    return dispatch(std::as_bytes(data), recon, weights, texel_count, values_per_texel, channels);
}

TexelErrorResult TexelErrorKernel::run(std::span<const uint16_t> data_half_bits, std::span<const float> recon,
                                       std::span<const float> weights, std::size_t texel_count,
                                       std::size_t values_per_texel, uint32_t channels) {
    require(precision_ == Precision::fp16, "texel_sse: half data given to an ", precision_name(precision_), " kernel");
    check_arguments(data_half_bits.size(), recon.size(), weights, texel_count, values_per_texel, channels);
    return dispatch(std::as_bytes(data_half_bits), recon, weights, texel_count, values_per_texel, channels);
}

TexelErrorResult TexelErrorKernel::dispatch(std::span<const std::byte> data, std::span<const float> recon,
                                            std::span<const float> weights, std::size_t texel_count,
                                            std::size_t values_per_texel, uint32_t channels) {
    const vk::WorkgroupGrid grid = vk::workgroup_grid(texel_count, ctx_->limits());

    // fp16 data is read as whole uints (two halves each): an odd count needs a padded last word.
    vk::Buffer data_buffer(*ctx_, (data.size() + 3) / 4 * 4, "texel_sse data");
    data_buffer.upload(data);
    vk::Buffer recon_buffer(*ctx_, recon.size_bytes(), "texel_sse recon");
    recon_buffer.upload(recon);
    // Without weights the shader does not read them, but the binding must still hold a buffer.
    const float unit_weight = 1.0f;
    const auto bound_weights = weights.empty() ? std::span<const float>(&unit_weight, 1) : weights;
    vk::Buffer weights_buffer(*ctx_, bound_weights.size_bytes(), "texel_sse weights");
    weights_buffer.upload(bound_weights);
    vk::Buffer sse_buffer(*ctx_, texel_count * sizeof(float), "texel_sse result");
    pipeline_.bind({data_buffer, recon_buffer, weights_buffer, sse_buffer});

    const TexelSsePush push{static_cast<uint32_t>(texel_count), static_cast<uint32_t>(values_per_texel), channels,
                            weights.empty() ? 0u : 1u, grid.items_per_row};
    vk::DeviceTimer timer(*ctx_);
    vk::CommandBuffer cmd(*ctx_);
    timer.start(cmd.handle());
    pipeline_.dispatch(cmd.handle(), grid.groups, push);
    timer.stop(cmd.handle());
    cmd.submit_and_wait("texel_sse dispatch");

    const auto sums = sse_buffer.download_vector<float>(texel_count);
    TexelErrorResult result;
    result.sse.assign(sums.begin(), sums.end());
    result.total = std::accumulate(result.sse.begin(), result.sse.end(), 0.0);
    result.rms = texel_rms(result.sse, weights, values_per_texel, channels);
    result.device_ms = timer.milliseconds();
    return result;
}

TexelErrorComparison compare_texel_sse(std::span<const double> sse, std::span<const double> reference) {
    require(sse.size() == reference.size(), "compare_texel_sse: ", sse.size(), " sums against ", reference.size(),
            " reference sums");
    auto relative = [](double value, double ref) { return std::abs(value - ref) / (ref != 0 ? std::abs(ref) : 1.0); };
    TexelErrorComparison c;
    for (std::size_t t = 0; t < sse.size(); ++t) {
        const double e = relative(sse[t], reference[t]);
        if (e > c.max_texel_relative_error || std::isnan(e)) {
            c.max_texel_relative_error = e;
            c.worst_texel = t;
            if (std::isnan(e)) break;  // nothing is worse
        }
    }
    c.total_relative_error = relative(std::accumulate(sse.begin(), sse.end(), 0.0),
                                      std::accumulate(reference.begin(), reference.end(), 0.0));
    return c;
}

double texel_sse_tolerance(std::size_t values_per_texel) {
    const double chain = std::ceil(static_cast<double>(values_per_texel) / kTexelSseWorkgroupSize) + 8;
    return 4 * (chain + 2) * std::ldexp(1.0, -24);  // + 2: the difference and its square
}

TexelErrorCheck check_texel_error_kernel(const vk::Context& ctx, Precision precision, std::size_t texel_count,
                                         std::size_t values_per_texel, uint32_t channels, bool weighted,
                                         uint32_t seed) {
    check_weights({}, values_per_texel, channels);
    require(texel_count <= std::numeric_limits<uint32_t>::max() / values_per_texel, "texel_sse check: ", texel_count,
            " texels x ", values_per_texel, " values are too many");
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> value(0.0f, 1.0f), offset(-0.2f, 0.2f), weight(0.25f, 2.0f);
    const std::size_t n = texel_count * values_per_texel;
    std::vector<float> data(n), recon(n);
    std::vector<uint16_t> half_bits;
    for (std::size_t i = 0; i < n; ++i) {
        data[i] = value(rng);
        recon[i] = data[i] + offset(rng);
    }
    if (precision == Precision::fp16) {
        half_bits.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            const Imath::half h(data[i]);
            half_bits[i] = h.bits();
            data[i] = static_cast<float>(h);  // what the kernel sees
        }
    }
    std::vector<float> weights;
    if (weighted)
        for (std::size_t s = 0; s < values_per_texel / channels; ++s) weights.push_back(weight(rng));

    TexelErrorKernel kernel(ctx, precision);
    const TexelErrorResult result = precision == Precision::fp16
                                        ? kernel.run(half_bits, recon, weights, texel_count, values_per_texel, channels)
                                        : kernel.run(data, recon, weights, texel_count, values_per_texel, channels);
    const auto reference = texel_sse_reference(data, recon, weights, texel_count, values_per_texel, channels);
    TexelErrorCheck check;
    check.comparison = compare_texel_sse(result.sse, reference);
    check.tolerance = texel_sse_tolerance(values_per_texel);
    check.rms = result.rms;
    check.reference_rms = texel_rms(reference, weights, values_per_texel, channels);
    check.device_ms = result.device_ms;
    return check;
}

}  // namespace btf
