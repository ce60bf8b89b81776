// The SRBF model on the Vulkan device: objective + gradient for a batch of texels
// (shaders/srbf_objective.comp) and reconstruction for arbitrary direction pairs
// (shaders/srbf_reconstruct.comp). Their double-precision twins are srbf_objective and
// srbf_predict (srbf_model.h); tests compare them.
//
// Data stays on the device: set_samples (directions, weights) once per level, set_data once per
// tile; each evaluate() then moves only the batch's parameters in and objectives and gradients out.
// The device buffers only grow: a later set_samples or set_data of the same size or less reuses them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "model/precision.h"
#include "model/srbf_model.h"
#include "vk/vulkan.h"

namespace btf {

// How the objective kernel organises its work (same math, same results up to float rounding):
//   chunks  srbf_objective.comp: a workgroup shares each chunk of samples' work through shared memory
//           (threads over samples, then over lobes); registers stay few. For GPUs.
//   lanes   srbf_objective_lanes.comp: every invocation streams its own samples and keeps all lobes'
//           gradients itself, J a specialization constant; no barriers in the hot loop; the per-sample
//           inputs (data, directions, weights) read as uniform texel buffers, which lavapipe gathers as
//           vectors. For devices that run invocations as CPU SIMD lanes (lavapipe), where it is ~20
//           times faster (bench_objective).
//   automatic  lanes on CPU devices, chunks elsewhere.
enum class ObjectiveLayout { automatic, chunks, lanes };

// What evaluate() differentiates. Variable projection solves the amplitudes F itself and needs
// the gradient of the other parameters only (at its solved amplitudes dE/dF is 0 anyway): `held`
// leaves F's entries out, which the lanes kernel then does not accumulate (bench_objective: 0.90-0.93
// of the time on an AVX2 EPYC, J = 20); the chunks kernel computes them and the host drops them.
enum class Amplitudes { differentiated, held };

// Samples per lane and step of the lanes kernels' sample loops (their specialization constant
// SAMPLE_BLOCK), 1 to kMax. A larger block writes each accumulator less often (every write of a
// loop-carried value is a masked select on lavapipe), a smaller one keeps fewer values live. Same
// results up to float rounding; the chunks layout has no blocks. The defaults are the measured best
// (bench_objective --sample-blocks, in one process; docs/MEASUREMENTS.md): on an AVX2 EPYC both
// kernels run 0-7% faster at 4 than at 2 and the driver compiles them faster (Gram 10 s against 19,
// J = 20); on an AVX-512 Xeon 2, 4 and 8 ran within the machine's noise of each other.
struct LanesSampleBlocks {
    static constexpr uint32_t kMax = 8;
    uint32_t objective = 4;
    uint32_t gram = 4;
};

class SrbfObjectiveKernel {
public:
    // The context must outlive the kernel. Throws btf::Error for an invalid shape or block.
    SrbfObjectiveKernel(const vk::Context& ctx, const ModelShape& shape, Precision data_precision,
                        ObjectiveLayout layout = ObjectiveLayout::automatic, LanesSampleBlocks blocks = {});
    // The layout in use (never automatic).
    ObjectiveLayout layout() const { return layout_; }
    const LanesSampleBlocks& sample_blocks() const { return blocks_; }

    const ModelShape& shape() const { return shape_; }
    // The samples' directions and optional weights (empty: all 1; else one per sample, finite, >= 0).
    void set_samples(const SampleDirections& samples);
    // Texel-major data of texel_count texels, samples() * 3 values each, in the kernel's precision
    // (fp16: IEEE half bit patterns; fp32: floats): the level store's layout, so a tile uploads as is.
    void set_data(std::span<const std::byte> data, std::size_t texel_count);
    std::size_t sample_count() const { return sample_count_; }
    // Changes with every set_samples and set_data (and is never 0 after the first): a result kept
    // against it is still the kernel's answer while it has not changed.
    uint64_t inputs_version() const { return inputs_version_; }

    // For each batch slot i, texel texels[i] of the data with parameters params[i * P .. (i + 1) * P)
    // (P = shape().param_count()): objective[i] = E_b and gradient[i * P ..] = dE_b/dparams, with
    // the amplitudes' entries 0 where they are `held`.
    void evaluate(std::span<const uint32_t> texels, std::span<const float> params, std::span<double> objective,
                  std::span<float> gradient, Amplitudes amplitudes = Amplitudes::differentiated);
    // The amplitudes' normal equations (srbf_gram.comp; twin srbf_gram in em_start.h) for the same
    // batch layout as evaluate(): out[i * gram_size() ..] holds texel i's lower triangle of A
    // (row-major, index j (j + 1) / 2 + l), then B (J x 3, row-major).
    void gram(std::span<const uint32_t> texels, std::span<const float> params, std::span<float> out);
    std::size_t gram_size() const { return std::size_t{shape_.lobes} * (shape_.lobes + 1) / 2 + 3 * std::size_t{shape_.lobes}; }
    // Device time of the last evaluate() (timestamps), where the device has them.
    std::optional<double> last_device_ms() const { return last_device_ms_; }
    // Bytes moved between host and device by the last evaluate() (parameters in, results out).
    std::size_t last_transfer_bytes() const { return last_transfer_bytes_; }
    // Wall seconds this kernel's calls have taken since it was made, by kind (each call returns when
    // the device is done): what a fit's profile adds up (LevelReport::stages).
    struct CallSeconds {
        double uploads = 0;    // set_samples and set_data
        double objective = 0;  // evaluate()
        double gram = 0;       // gram()
    };
    const CallSeconds& call_seconds() const { return call_seconds_; }

private:
    void ensure_batch_capacity(std::size_t slots);
    // A per-sample input's buffer (data, directions, weights) holding at least `bytes`: kept where it
    // does, made anew where not, usable as a uniform texel buffer where the layout reads it so.
    void reserve(std::optional<vk::Buffer>& buffer, std::size_t bytes, const char* name);

    const vk::Context* ctx_;
    ModelShape shape_;
    Precision precision_;
    ObjectiveLayout layout_;
    LanesSampleBlocks blocks_;
    // The objective's pipeline, its variant with the amplitudes held (the lanes layout's specialization
    // constant 2; the chunks kernel has none, and uses pipeline_ for both), and the Gram's.
    vk::ComputePipeline pipeline_;
    std::optional<vk::ComputePipeline> held_amplitudes_pipeline_;
    vk::ComputePipeline gram_pipeline_;
    std::size_t sample_count_ = 0, texel_count_ = 0, batch_capacity_ = 0;
    bool weighted_ = false;
    uint64_t inputs_version_ = 0;
    std::optional<vk::Buffer> data_, directions_, weights_, params_, slots_, objective_, gradient_, gram_;
    void upload_batch(std::span<const uint32_t> texels, std::span<const float> params);
    std::optional<double> last_device_ms_;
    std::size_t last_transfer_bytes_ = 0;
    CallSeconds call_seconds_;
};

class SrbfReconstructKernel {
public:
    SrbfReconstructKernel(const vk::Context& ctx, const ModelShape& shape);
    // params: slot_count models (P floats each). Returns, for each pair p of (lights[p], views[p]),
    // every slot's RGB: result[(p * slot_count + slot) * 3 + c]. clamp_negative clamps at 0.
    std::vector<float> run(std::span<const float> params, std::size_t slot_count, std::span<const Vec3> lights,
                           std::span<const Vec3> views, bool clamp_negative);

private:
    const vk::Context* ctx_;
    ModelShape shape_;
    vk::ComputePipeline pipeline_;
};

// The embedded shader variant names for a shape (shaders/CMakeLists.txt names them the same way).
std::string srbf_objective_variant(const ModelShape& shape, Precision precision, ObjectiveLayout layout);
// What `automatic` means on this device.
ObjectiveLayout resolve_layout(const vk::Context& ctx, ObjectiveLayout layout);
std::string srbf_reconstruct_variant(const ModelShape& shape);

}  // namespace btf
