#include "kernels/srbf_kernels.h"

#include <array>
#include <cmath>
#include <limits>

#include "base/error.h"
#include "base/timing.h"

namespace btf {
namespace {

// The shaders' push-constant blocks, member for member.
struct ObjectivePush {
    uint32_t slot_count, samples, lobes, use_weights, slots_per_row;
};
static_assert(sizeof(ObjectivePush) == 20);
struct ReconstructPush {
    uint32_t slot_count, pair_count, lobes, clamp_negative, items_per_row;
};
static_assert(sizeof(ReconstructPush) == 20);

constexpr uint32_t kObjectiveWorkgroup = 64;    // WG in srbf_objective.comp
constexpr uint32_t kReconstructWorkgroup = 64;  // local_size_x in srbf_reconstruct.comp

std::string family(const ModelShape& shape) { return shape.reparam == Reparam::mirror ? "mirror" : "linear"; }

// Set 0 of the objective (outputs: objective, gradient) and Gram (output: the normal equations)
// kernels: data, directions, weights, params, slots, then the outputs (srbf_objective_io.glsl). The
// lanes kernels read the first three as uniform texel buffers, the chunks kernels as storage buffers.
std::vector<vk::Binding> kernel_bindings(ObjectiveLayout layout, Precision precision, std::size_t outputs) {
    std::vector<vk::Binding> bindings(5 + outputs, vk::Binding::storage());
    if (layout == ObjectiveLayout::lanes) {
        bindings[0] = vk::Binding::texels(precision == Precision::fp16 ? VK_FORMAT_R32_UINT : VK_FORMAT_R32_SFLOAT);
        bindings[1] = vk::Binding::texels(VK_FORMAT_R32G32B32A32_SFLOAT);
        bindings[2] = vk::Binding::texels(VK_FORMAT_R32_SFLOAT);
    }
    return bindings;
}

std::vector<float> pack_directions(std::span<const Vec3> lights, std::span<const Vec3> views) {
    std::vector<float> packed;
    packed.reserve(lights.size() * 8);
    for (std::size_t s = 0; s < lights.size(); ++s)
        for (const Vec3& d : {lights[s], views[s]})
            packed.insert(packed.end(), {static_cast<float>(d.x), static_cast<float>(d.y), static_cast<float>(d.z), 0.0f});
    return packed;
}

uint32_t to_u32(std::size_t n, const char* what) {
    require(n <= std::numeric_limits<uint32_t>::max(), what, " (", n, ") exceeds the shaders' 32-bit indices");
    return static_cast<uint32_t>(n);
}

// `blocks`, each checked to be one the lanes kernels take.
LanesSampleBlocks checked_blocks(LanesSampleBlocks blocks) {
    for (const uint32_t block : {blocks.objective, blocks.gram})
        require(block >= 1 && block <= LanesSampleBlocks::kMax, "srbf_objective: a sample block of ", block,
                " (the lanes kernels take 1 to ", LanesSampleBlocks::kMax, " samples per lane and step)");
    return blocks;
}

vk::ComputePipeline objective_pipeline(const vk::Context& ctx, const ModelShape& shape, Precision precision,
                                       ObjectiveLayout layout, const LanesSampleBlocks& blocks, Amplitudes amplitudes) {
    const std::array<uint32_t, 3> constants{shape.lobes, blocks.objective, amplitudes == Amplitudes::differentiated ? 1u : 0u};
    return vk::ComputePipeline::embedded(ctx, srbf_objective_variant(shape, precision, layout),
                                         kernel_bindings(layout, precision, 2), sizeof(ObjectivePush), constants);
}

}  // namespace

std::string srbf_objective_variant(const ModelShape& shape, Precision precision, ObjectiveLayout layout) {
    return cat("srbf_objective", layout == ObjectiveLayout::lanes ? "_lanes" : "", "_k", shape.modes, "_", family(shape),
               precision == Precision::fp16 ? "_f16" : "_f32");
}

ObjectiveLayout resolve_layout(const vk::Context& ctx, ObjectiveLayout layout) {
    if (layout != ObjectiveLayout::automatic) return layout;
    return ctx.device_info().type == VK_PHYSICAL_DEVICE_TYPE_CPU ? ObjectiveLayout::lanes : ObjectiveLayout::chunks;
}

std::string srbf_reconstruct_variant(const ModelShape& shape) {
    return cat("srbf_reconstruct_k", shape.modes, "_", family(shape));
}

SrbfObjectiveKernel::SrbfObjectiveKernel(const vk::Context& ctx, const ModelShape& shape, Precision data_precision,
                                         ObjectiveLayout layout, LanesSampleBlocks blocks)
    : ctx_(&ctx),
      shape_((shape.validate(), shape)),
      precision_(data_precision),
      layout_(resolve_layout(ctx, layout)),
      blocks_(checked_blocks(blocks)),
      // Specialization constants: 0 J (both layouts), 1 the lanes kernels' sample block, 2 whether the
      // lanes objective differentiates the amplitudes (the chunks kernels declare neither 1 nor 2, and
      // Vulkan ignores a map entry without a constant). lavapipe compiles a pipeline when it first runs;
      // a GPU driver may at creation, so the chunks layout makes no second, identical pipeline.
      pipeline_(objective_pipeline(ctx, shape, data_precision, layout_, blocks_, Amplitudes::differentiated)),
      held_amplitudes_pipeline_(layout_ == ObjectiveLayout::lanes
                                    ? std::optional(objective_pipeline(ctx, shape, data_precision, layout_, blocks_, Amplitudes::held))
                                    : std::nullopt),
      gram_pipeline_(vk::ComputePipeline::embedded(
          ctx,
          cat("srbf_gram", layout_ == ObjectiveLayout::lanes ? (shape.lobes <= 32 ? "_lanes_unrolled" : "_lanes") : "", "_k",
              shape.modes, "_", family(shape),
              data_precision == Precision::fp16 ? "_f16" : "_f32"),
          kernel_bindings(layout_, data_precision, 1), sizeof(ObjectivePush),
          std::array<uint32_t, 2>{shape.lobes, blocks_.gram})) {
    require(kObjectiveWorkgroup <= ctx.limits().maxComputeWorkGroupInvocations, "srbf_objective: the device runs at most ",
            ctx.limits().maxComputeWorkGroupInvocations, " invocations per workgroup, the kernel needs ", kObjectiveWorkgroup);
}

void SrbfObjectiveKernel::set_samples(const SampleDirections& samples) {
    const AddsSeconds timed(call_seconds_.uploads);
    require(samples.size() > 0, "srbf_objective: no samples");
    require(samples.views.size() == samples.size(), "srbf_objective: ", samples.size(), " lights but ",
            samples.views.size(), " views");
    require(samples.weights.empty() || samples.weights.size() == samples.size(), "srbf_objective: ",
            samples.weights.size(), " weights for ", samples.size(), " samples");
    for (std::size_t s = 0; s < samples.weights.size(); ++s)
        require(std::isfinite(samples.weights[s]) && samples.weights[s] >= 0, "srbf_objective: weight of sample ", s,
                " is ", samples.weights[s], " (weights are finite and non-negative)");
    ++inputs_version_;
    if (sample_count_ != samples.size()) texel_count_ = 0;  // data of another sample count is meaningless now
    sample_count_ = samples.size();
    const auto packed = pack_directions(samples.lights, samples.views);
    reserve(directions_, packed.size() * sizeof(float), "srbf directions");
    directions_->upload(packed);
    weighted_ = !samples.weights.empty();
    const float unit = 1.0f;  // the binding needs a buffer even when the shader does not read it
    const auto bound = weighted_ ? samples.weights : std::span<const float>(&unit, 1);
    reserve(weights_, bound.size_bytes(), "srbf weights");
    weights_->upload(bound);
}

void SrbfObjectiveKernel::reserve(std::optional<vk::Buffer>& buffer, std::size_t bytes, const char* name) {
    if (!buffer || buffer->size() < bytes)
        buffer.emplace(*ctx_, bytes, name, layout_ == ObjectiveLayout::lanes ? VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT : 0);
}

void SrbfObjectiveKernel::set_data(std::span<const std::byte> data, std::size_t texel_count) {
    const AddsSeconds timed(call_seconds_.uploads);
    require(sample_count_ > 0, "srbf_objective: set_samples must come before set_data");
    require(texel_count > 0, "srbf_objective: no texels");
    const std::size_t expected = texel_count * sample_count_ * 3 * bytes_per_value(precision_);
    require(data.size() == expected, "srbf_objective: ", data.size(), " data bytes; ", texel_count, " texels x ",
            sample_count_, " samples x 3 ", precision_name(precision_), " values need ", expected);
    to_u32(texel_count * sample_count_ * 3, "data values");
    ++inputs_version_;
    // fp16 values are read as whole uints (two halves each): round the size up to a word.
    reserve(data_, (data.size() + 3) / 4 * 4, "srbf data");
    data_->upload(data);
    texel_count_ = texel_count;
}

void SrbfObjectiveKernel::ensure_batch_capacity(std::size_t slots) {
    if (slots <= batch_capacity_) return;
    const std::size_t P = shape_.param_count();
    params_.emplace(*ctx_, slots * P * sizeof(float), "srbf params");
    gradient_.emplace(*ctx_, slots * P * sizeof(float), "srbf gradient");
    slots_.emplace(*ctx_, slots * sizeof(uint32_t), "srbf slots");
    objective_.emplace(*ctx_, slots * sizeof(float), "srbf objective");
    gram_.emplace(*ctx_, slots * gram_size() * sizeof(float), "srbf gram");
    batch_capacity_ = slots;
}

void SrbfObjectiveKernel::upload_batch(std::span<const uint32_t> texels, std::span<const float> params) {
    require(texel_count_ > 0, "srbf_objective: set_data must come before evaluating");
    const std::size_t n = texels.size(), P = shape_.param_count();
    require(n > 0, "srbf_objective: empty batch");
    require(params.size() == n * P, "srbf_objective: ", params.size(), " parameters for ", n, " texels x ", P);
    for (std::size_t i = 0; i < n; ++i)
        require(texels[i] < texel_count_, "srbf_objective: batch slot ", i, " names texel ", texels[i], " of ",
                texel_count_);
    to_u32(n * P, "batch parameters");
    ensure_batch_capacity(n);
    params_->upload(params);
    slots_->upload(texels);
}

void SrbfObjectiveKernel::gram(std::span<const uint32_t> texels, std::span<const float> params, std::span<float> out) {
    const AddsSeconds timed(call_seconds_.gram);
    const std::size_t n = texels.size();
    require(out.size() == n * gram_size(), "srbf_gram: output holds ", out.size(), " for ", n, " texels x ", gram_size());
    upload_batch(texels, params);
    gram_pipeline_.bind({*data_, *directions_, *weights_, *params_, *slots_, *gram_});
    const vk::WorkgroupGrid grid = vk::workgroup_grid(n, ctx_->limits());
    const ObjectivePush push{static_cast<uint32_t>(n), static_cast<uint32_t>(sample_count_), shape_.lobes,
                             weighted_ ? 1u : 0u, grid.items_per_row};
    vk::CommandBuffer cmd(*ctx_);
    gram_pipeline_.dispatch(cmd.handle(), grid.groups, push);
    cmd.submit_and_wait("srbf_gram dispatch");
    gram_->download(std::as_writable_bytes(out));
}

void SrbfObjectiveKernel::evaluate(std::span<const uint32_t> texels, std::span<const float> params,
                                   std::span<double> objective, std::span<float> gradient, Amplitudes amplitudes) {
    const AddsSeconds timed(call_seconds_.objective);
    const std::size_t n = texels.size(), P = shape_.param_count();
    require(objective.size() == n, "srbf_objective: objective holds ", objective.size(), " for ", n, " texels");
    require(gradient.size() == n * P, "srbf_objective: gradient holds ", gradient.size(), " for ", n, " x ", P);
    upload_batch(texels, params);
    vk::ComputePipeline& pipeline =
        amplitudes == Amplitudes::held && held_amplitudes_pipeline_ ? *held_amplitudes_pipeline_ : pipeline_;
    pipeline.bind({*data_, *directions_, *weights_, *params_, *slots_, *objective_, *gradient_});

    const vk::WorkgroupGrid grid = vk::workgroup_grid(n, ctx_->limits());
    const ObjectivePush push{static_cast<uint32_t>(n), static_cast<uint32_t>(sample_count_), shape_.lobes,
                             weighted_ ? 1u : 0u, grid.items_per_row};
    vk::DeviceTimer timer(*ctx_);
    vk::CommandBuffer cmd(*ctx_);
    timer.start(cmd.handle());
    pipeline.dispatch(cmd.handle(), grid.groups, push);
    timer.stop(cmd.handle());
    cmd.submit_and_wait("srbf_objective dispatch");

    const auto e = objective_->download_vector<float>(n);
    for (std::size_t i = 0; i < n; ++i) objective[i] = e[i];
    gradient_->download(std::as_writable_bytes(gradient));
    if (amplitudes == Amplitudes::held && !held_amplitudes_pipeline_)  // the chunks kernel computes them regardless
        for (std::size_t i = 0; i < n; ++i)
            for (uint32_t j = 0; j < shape_.lobes; ++j) std::fill_n(&gradient[i * P + shape_.lobe_offset(j)], 3, 0.0f);
    last_device_ms_ = timer.milliseconds();
    last_transfer_bytes_ = params.size_bytes() + texels.size_bytes() + n * sizeof(float) + gradient.size_bytes();
}

SrbfReconstructKernel::SrbfReconstructKernel(const vk::Context& ctx, const ModelShape& shape)
    : ctx_(&ctx),
      shape_((shape.validate(), shape)),
      pipeline_(vk::ComputePipeline::embedded(ctx, srbf_reconstruct_variant(shape), 3, sizeof(ReconstructPush))) {}

std::vector<float> SrbfReconstructKernel::run(std::span<const float> params, std::size_t slot_count,
                                              std::span<const Vec3> lights, std::span<const Vec3> views,
                                              bool clamp_negative) {
    const std::size_t P = shape_.param_count();
    require(slot_count > 0 && params.size() == slot_count * P, "srbf_reconstruct: ", params.size(), " parameters for ",
            slot_count, " texels x ", P);
    require(!lights.empty() && lights.size() == views.size(), "srbf_reconstruct: ", lights.size(), " lights and ",
            views.size(), " views (one of each per pair, at least one pair)");
    const std::size_t items = slot_count * lights.size();
    to_u32(items * 3, "reconstructed values");
    vk::Buffer params_buffer(*ctx_, params.size_bytes(), "srbf params");
    params_buffer.upload(params);
    const auto packed = pack_directions(lights, views);
    vk::Buffer directions(*ctx_, packed.size() * sizeof(float), "srbf pairs");
    directions.upload(packed);
    vk::Buffer output(*ctx_, items * 3 * sizeof(float), "srbf reconstruction");
    pipeline_.bind({params_buffer, directions, output});
    const uint64_t groups = (items + kReconstructWorkgroup - 1) / kReconstructWorkgroup;
    const vk::WorkgroupGrid grid = vk::workgroup_grid(groups, ctx_->limits());
    const ReconstructPush push{static_cast<uint32_t>(slot_count), static_cast<uint32_t>(lights.size()), shape_.lobes,
                               clamp_negative ? 1u : 0u, grid.items_per_row * kReconstructWorkgroup};
    vk::CommandBuffer cmd(*ctx_);
    pipeline_.dispatch(cmd.handle(), grid.groups, push);
    cmd.submit_and_wait("srbf_reconstruct dispatch");
    return output.download_vector<float>(items * 3);
}

}  // namespace btf
