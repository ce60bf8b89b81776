// Per-texel weighted sum of squared errors between measured data and a reconstruction: the kernel
// shaders/texel_sse.comp and its double-precision CPU twin.
//
// Layout (both): texel-major, texel t's values at [t * values_per_texel, (t + 1) * values_per_texel),
// each sample's `channels` values together, so value i of a texel belongs to sample i / channels.
//
//   sse[t] = sum_i w[i / channels] * (data[t * n + i] - recon[t * n + i])^2,   n = values_per_texel
//
// `weights` is empty (every weight 1) or holds one finite, non-negative weight per sample
// (values_per_texel / channels of them). Sizes are checked: data and recon hold texel_count *
// values_per_texel values (at most 2^32 - 1, the shader indexes with 32 bits), texel_count and
// values_per_texel are at least 1 and channels divides values_per_texel; anything else throws
// btf::Error saying what is wrong.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "model/precision.h"
#include "vk/vulkan.h"

namespace btf {

// The shader's WORKGROUP_SIZE (shaders/texel_sse.comp): invocations that share one texel's values.
inline constexpr uint32_t kTexelSseWorkgroupSize = 256;

// The CPU twin, in double precision. For fp16 data, pass the half values converted to float.
std::vector<double> texel_sse_reference(std::span<const float> data, std::span<const float> recon,
                                        std::span<const float> weights, std::size_t texel_count,
                                        std::size_t values_per_texel, uint32_t channels);

// The weighted RMS error over all texels: sqrt(sum_t sse[t] / (texel_count * sum_i w[i / channels])),
// summed in double (the plain RMS when weights is empty). Throws when the weights sum to 0.
double texel_rms(std::span<const double> sse, std::span<const float> weights, std::size_t values_per_texel,
                 uint32_t channels);

struct TexelErrorResult {
    std::vector<double> sse;           // per texel (float sums from the device)
    double total = 0;                  // sum of sse, in double
    double rms = 0;                    // texel_rms(sse, ...)
    std::optional<double> device_ms;   // the dispatch's device time; nullopt without timestamps
};

// The GPU kernel. Keeps a reference to `ctx`, which must outlive it (and stay where it is). Each
// run() uploads its inputs to fresh buffers, dispatches one workgroup per texel (a 2-D grid where
// there are more texels than the device's maximum x count) and waits for the result.
class TexelErrorKernel {
public:
    TexelErrorKernel(const vk::Context& ctx, Precision data_precision);

    Precision precision() const { return precision_; }

    // fp32 kernels: data as float.
    TexelErrorResult run(std::span<const float> data, std::span<const float> recon, std::span<const float> weights,
                         std::size_t texel_count, std::size_t values_per_texel, uint32_t channels);
    // fp16 kernels: data as IEEE half bit patterns (Imath::half::bits()).
    TexelErrorResult run(std::span<const uint16_t> data_half_bits, std::span<const float> recon,
                         std::span<const float> weights, std::size_t texel_count, std::size_t values_per_texel,
                         uint32_t channels);

private:
    TexelErrorResult dispatch(std::span<const std::byte> data, std::span<const float> recon, std::span<const float> weights,
                              std::size_t texel_count, std::size_t values_per_texel, uint32_t channels);

    const vk::Context* ctx_;
    Precision precision_;
    vk::ComputePipeline pipeline_;  // bound to each run's buffers in turn
};

// How far a kernel's result is from the CPU twin's: the largest per-texel relative error
// |sse - ref| / |ref| (an absolute error where ref is 0), the texel where it is, and the relative
// error of the total.
struct TexelErrorComparison {
    double max_texel_relative_error = 0;
    std::size_t worst_texel = 0;
    double total_relative_error = 0;
};
TexelErrorComparison compare_texel_sse(std::span<const double> sse, std::span<const double> reference);

// The relative error per texel (and of the total) within which a correct kernel stays: the device
// sums in float, each invocation ceil(values_per_texel / 256) terms in sequence and then an 8-level
// tree, a few roundings of 2^-24 per step of positive terms; with a 4x margin.
double texel_sse_tolerance(std::size_t values_per_texel);

// The kernel against the CPU twin on random data (uniform in [0, 1), the reconstruction off by up to
// +-0.2, weights in [0.25, 2) when `weighted`), the same for a given seed. For fp16 the twin gets the
// data rounded to half, as the kernel does. Used by `btf-devices --self-test` and the tests.
struct TexelErrorCheck {
    TexelErrorComparison comparison;
    double tolerance = 0;       // texel_sse_tolerance(values_per_texel)
    double rms = 0;             // the kernel's
    double reference_rms = 0;   // the twin's
    std::optional<double> device_ms;
    bool passed() const {
        return comparison.max_texel_relative_error <= tolerance && comparison.total_relative_error <= tolerance;
    }
};
TexelErrorCheck check_texel_error_kernel(const vk::Context& ctx, Precision precision, std::size_t texel_count,
                                         std::size_t values_per_texel, uint32_t channels, bool weighted,
                                         uint32_t seed = 1);

}  // namespace btf
