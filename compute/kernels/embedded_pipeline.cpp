// ComputePipeline::embedded: pipelines from the kernels built into the library. Part of btf_compute,
// not btf_vulkan, so that programs that only render (the viewer) do not link the fitter's kernels.
#include <stdexcept>
#include <string>

#include <btf/embedded_shaders.h>

#include "vk/vulkan.h"

namespace btf::vk {

namespace {

std::span<const uint32_t> built_in_spirv(std::string_view variant) {
    try {
        return shaders::find(variant);
    } catch (const std::out_of_range&) {
        std::string known;
        for (const auto name : shaders::names()) known += cat(known.empty() ? "" : ", ", name);
        fail("no shader variant '", variant, "' is built in (there are: ", known, ")");
    }
}

}  // namespace

ComputePipeline ComputePipeline::embedded(const Context& ctx, std::string_view variant, uint32_t storage_buffer_count,
                                          uint32_t push_constant_bytes, std::span<const uint32_t> specialization) {
    return ComputePipeline(ctx, std::string(variant), built_in_spirv(variant), storage_buffer_count, push_constant_bytes,
                           specialization);
}

ComputePipeline ComputePipeline::embedded(const Context& ctx, std::string_view variant, std::span<const Binding> bindings,
                                          uint32_t push_constant_bytes, std::span<const uint32_t> specialization) {
    return ComputePipeline(ctx, std::string(variant), built_in_spirv(variant), bindings, push_constant_bytes,
                           specialization);
}

}  // namespace btf::vk
