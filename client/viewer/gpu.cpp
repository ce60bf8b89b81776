#include "gpu.h"

#include <vector>

#include "base/error.h"
#include "base/resources.h"

namespace btf::viewer {

Image::Image(const vk::Context& ctx, const ImageSpec& spec, const std::string& name) : spec_(spec) {
    const VkDevice device = ctx.device();
    const auto& limits = ctx.limits();
    require(spec.extent.width >= 1 && spec.extent.height >= 1 && spec.extent.width <= limits.maxImageDimension2D &&
                spec.extent.height <= limits.maxImageDimension2D,
            "image '", name, "': ", spec.extent.width, "x", spec.extent.height, " texels (this device allows 1 to ",
            limits.maxImageDimension2D, " each way)");
    require(spec.layers >= 1 && spec.layers <= limits.maxImageArrayLayers, "image '", name, "': ", spec.layers,
            " layers (this device allows at most ", limits.maxImageArrayLayers, ")");
    VkImageCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO;
    info.imageType = VK_IMAGE_TYPE_2D;
    info.format = spec.format;
    info.extent = {spec.extent.width, spec.extent.height, 1};
    info.mipLevels = spec.levels;
    info.arrayLayers = spec.layers;
    info.samples = VK_SAMPLE_COUNT_1_BIT;
    info.tiling = VK_IMAGE_TILING_OPTIMAL;
    info.usage = spec.usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    info.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    VkImage image = VK_NULL_HANDLE;
    vk::check(vkCreateImage(device, &info, nullptr, &image), "vkCreateImage (", name, ", ", spec.extent.width, "x",
              spec.extent.height, " x ", spec.layers, " layers, ", spec.levels, " levels)");
    image_ = OwnedImage(device, image);

    VkMemoryRequirements requirements{};
    vkGetImageMemoryRequirements(device, image, &requirements);
    const auto type = vk::find_memory_type(ctx.memory_properties(), requirements.memoryTypeBits,
                                           VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
    require(type.has_value(), "image '", name, "': the device has no device-local memory type for it");
    VkMemoryAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    alloc.allocationSize = requirements.size;
    alloc.memoryTypeIndex = *type;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    vk::check(vkAllocateMemory(device, &alloc, nullptr, &memory), "vkAllocateMemory (image '", name, "', ",
              format_bytes(requirements.size), ")");
    memory_ = OwnedMemory(device, memory);
    vk::check(vkBindImageMemory(device, image, memory, 0), "vkBindImageMemory (", name, ")");

    VkImageViewCreateInfo view{};
    view.sType = VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO;
    view.image = image;
    view.viewType = spec.view_type;
    view.format = spec.format;
    view.subresourceRange = {spec.aspect, 0, spec.levels, 0, spec.layers};
    VkImageView handle = VK_NULL_HANDLE;
    vk::check(vkCreateImageView(device, &view, nullptr, &handle), "vkCreateImageView (", name, ")");
    view_ = OwnedImageView(device, handle);
}

void transition(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect, VkImageLayout from, VkImageLayout to,
                VkPipelineStageFlags src_stage, VkAccessFlags src_access, VkPipelineStageFlags dst_stage,
                VkAccessFlags dst_access) {
    VkImageMemoryBarrier barrier{};
    barrier.sType = VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER;
    barrier.srcAccessMask = src_access;
    barrier.dstAccessMask = dst_access;
    barrier.oldLayout = from;
    barrier.newLayout = to;
    barrier.srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    barrier.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
    barrier.image = image;
    barrier.subresourceRange = {aspect, 0, VK_REMAINING_MIP_LEVELS, 0, VK_REMAINING_ARRAY_LAYERS};
    vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, nullptr, 0, nullptr, 1, &barrier);
}

OwnedShaderModule make_shader_module(VkDevice device, std::span<const uint32_t> spirv, const std::string& name) {
    VkShaderModuleCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
    info.codeSize = spirv.size_bytes();
    info.pCode = spirv.data();
    VkShaderModule module = VK_NULL_HANDLE;
    vk::check(vkCreateShaderModule(device, &info, nullptr, &module), "vkCreateShaderModule (", name, ")");
    return OwnedShaderModule(device, module);
}

OwnedRenderPass make_render_pass(VkDevice device, VkFormat color, VkFormat depth, VkImageLayout final_layout,
                                 ColorLoad color_load) {
    const bool load = color_load == ColorLoad::load;
    VkAttachmentDescription attachments[2]{};
    attachments[0].format = color;
    attachments[0].samples = VK_SAMPLE_COUNT_1_BIT;
    attachments[0].loadOp = load ? VK_ATTACHMENT_LOAD_OP_LOAD : VK_ATTACHMENT_LOAD_OP_CLEAR;
    attachments[0].storeOp = VK_ATTACHMENT_STORE_OP_STORE;
    attachments[0].stencilLoadOp = VK_ATTACHMENT_LOAD_OP_DONT_CARE;
    attachments[0].stencilStoreOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    attachments[0].initialLayout = load ? final_layout : VK_IMAGE_LAYOUT_UNDEFINED;
    attachments[0].finalLayout = final_layout;
    attachments[1] = attachments[0];
    attachments[1].format = depth;
    attachments[1].loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR;
    attachments[1].storeOp = VK_ATTACHMENT_STORE_OP_DONT_CARE;
    attachments[1].initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
    attachments[1].finalLayout = VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL;
    const VkAttachmentReference color_ref{0, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL};
    const VkAttachmentReference depth_ref{1, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL};
    VkSubpassDescription subpass{};
    subpass.pipelineBindPoint = VK_PIPELINE_BIND_POINT_GRAPHICS;
    subpass.colorAttachmentCount = 1;
    subpass.pColorAttachments = &color_ref;
    subpass.pDepthStencilAttachment = &depth_ref;
    // The attachments' previous contents (an earlier frame, a presented image, an accumulation a resolve
    // pass read) are done with before this pass writes them, and a loaded colour's earlier writes are
    // visible to its blending; what the pass writes is ordered before later transfers (read-backs) and
    // fragment shaders (a resolve pass reading an accumulation).
    VkSubpassDependency dependencies[2]{};
    dependencies[0].srcSubpass = VK_SUBPASS_EXTERNAL;
    dependencies[0].dstSubpass = 0;
    dependencies[0].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | VK_PIPELINE_STAGE_LATE_FRAGMENT_TESTS_BIT |
                                   VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT;
    dependencies[0].dstStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT | VK_PIPELINE_STAGE_EARLY_FRAGMENT_TESTS_BIT;
    dependencies[0].srcAccessMask = VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                                    (load ? VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT : 0);
    dependencies[0].dstAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT |
                                    VK_ACCESS_DEPTH_STENCIL_ATTACHMENT_READ_BIT | (load ? VK_ACCESS_COLOR_ATTACHMENT_READ_BIT : 0);
    dependencies[1].srcSubpass = 0;
    dependencies[1].dstSubpass = VK_SUBPASS_EXTERNAL;
    dependencies[1].srcStageMask = VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT;
    dependencies[1].dstStageMask = VK_PIPELINE_STAGE_TRANSFER_BIT | VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT;
    dependencies[1].srcAccessMask = VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT;
    dependencies[1].dstAccessMask = VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_SHADER_READ_BIT;
    VkRenderPassCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_RENDER_PASS_CREATE_INFO;
    info.attachmentCount = 2;
    info.pAttachments = attachments;
    info.subpassCount = 1;
    info.pSubpasses = &subpass;
    info.dependencyCount = 2;
    info.pDependencies = dependencies;
    VkRenderPass pass = VK_NULL_HANDLE;
    vk::check(vkCreateRenderPass(device, &info, nullptr, &pass), "vkCreateRenderPass");
    return OwnedRenderPass(device, pass);
}

OwnedFramebuffer make_framebuffer(VkDevice device, VkRenderPass pass, VkImageView color, VkImageView depth, VkExtent2D extent) {
    const VkImageView attachments[2] = {color, depth};
    VkFramebufferCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_FRAMEBUFFER_CREATE_INFO;
    info.renderPass = pass;
    info.attachmentCount = 2;
    info.pAttachments = attachments;
    info.width = extent.width;
    info.height = extent.height;
    info.layers = 1;
    VkFramebuffer framebuffer = VK_NULL_HANDLE;
    vk::check(vkCreateFramebuffer(device, &info, nullptr, &framebuffer), "vkCreateFramebuffer (", extent.width, "x",
              extent.height, ")");
    return OwnedFramebuffer(device, framebuffer);
}

bool format_supports(VkPhysicalDevice device, VkFormat format, VkFormatFeatureFlags features) {
    VkFormatProperties properties{};
    vkGetPhysicalDeviceFormatProperties(device, format, &properties);
    return (properties.optimalTilingFeatures & features) == features;
}

}  // namespace btf::viewer
