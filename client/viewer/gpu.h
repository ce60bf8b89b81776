// The viewer's Vulkan objects beyond compute/vk's (which owns the instance, device, queue and
// buffers): images with their views, samplers, render passes, framebuffers and graphics pipelines,
// each owned by one RAII handle. Every VkResult goes through btf::vk::check. Objects keep the
// VkDevice they were made on; the vk::Context must outlive them.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <utility>

#include <vulkan/vulkan.h>

#include "vk/vulkan.h"

namespace btf::viewer {

// Owns one device-level handle and destroys it with `Destroy` (vkDestroyImage, vkFreeMemory, ...).
template <class Handle, void (*Destroy)(VkDevice, Handle, const VkAllocationCallbacks*)>
class Owned {
public:
    Owned() = default;
    Owned(VkDevice device, Handle handle) : device_(device), handle_(handle) {}
    ~Owned() { reset(); }
    Owned(Owned&& other) noexcept : device_(other.device_), handle_(std::exchange(other.handle_, VK_NULL_HANDLE)) {}
    Owned& operator=(Owned&& other) noexcept {
        if (this != &other) {
            reset();
            device_ = other.device_;
            handle_ = std::exchange(other.handle_, VK_NULL_HANDLE);
        }
        return *this;
    }
    Owned(const Owned&) = delete;
    Owned& operator=(const Owned&) = delete;

    Handle get() const { return handle_; }
    explicit operator bool() const { return handle_ != VK_NULL_HANDLE; }
    void reset() noexcept {
        if (handle_ != VK_NULL_HANDLE) Destroy(device_, handle_, nullptr);
        handle_ = VK_NULL_HANDLE;
    }

private:
    VkDevice device_ = VK_NULL_HANDLE;
    Handle handle_ = VK_NULL_HANDLE;
};

using OwnedMemory = Owned<VkDeviceMemory, vkFreeMemory>;
using OwnedImage = Owned<VkImage, vkDestroyImage>;
using OwnedImageView = Owned<VkImageView, vkDestroyImageView>;
using OwnedSampler = Owned<VkSampler, vkDestroySampler>;
using OwnedRenderPass = Owned<VkRenderPass, vkDestroyRenderPass>;
using OwnedFramebuffer = Owned<VkFramebuffer, vkDestroyFramebuffer>;
using OwnedShaderModule = Owned<VkShaderModule, vkDestroyShaderModule>;
using OwnedPipelineLayout = Owned<VkPipelineLayout, vkDestroyPipelineLayout>;
using OwnedPipeline = Owned<VkPipeline, vkDestroyPipeline>;
using OwnedDescriptorSetLayout = Owned<VkDescriptorSetLayout, vkDestroyDescriptorSetLayout>;
using OwnedDescriptorPool = Owned<VkDescriptorPool, vkDestroyDescriptorPool>;
using OwnedCommandPool = Owned<VkCommandPool, vkDestroyCommandPool>;
using OwnedSemaphore = Owned<VkSemaphore, vkDestroySemaphore>;
using OwnedFence = Owned<VkFence, vkDestroyFence>;

struct ImageSpec {
    VkExtent2D extent{};
    uint32_t levels = 1;
    uint32_t layers = 1;
    VkFormat format = VK_FORMAT_UNDEFINED;
    VkImageUsageFlags usage = 0;
    VkImageAspectFlags aspect = VK_IMAGE_ASPECT_COLOR_BIT;
    VkImageViewType view_type = VK_IMAGE_VIEW_TYPE_2D;
};

// A 2-D image (or array) in device-local memory with a view of all its levels and layers. Throws
// btf::Error naming `name` when the device cannot make it (size over its limits, out of memory).
class Image {
public:
    Image(const vk::Context& ctx, const ImageSpec& spec, const std::string& name);
    VkImage handle() const { return image_.get(); }
    VkImageView view() const { return view_.get(); }
    const ImageSpec& spec() const { return spec_; }

private:
    ImageSpec spec_;
    OwnedImage image_;
    OwnedMemory memory_;
    OwnedImageView view_;
};

// A layout transition of every level and layer of `image` with the barrier's stages and accesses.
void transition(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect, VkImageLayout from, VkImageLayout to,
                VkPipelineStageFlags src_stage, VkAccessFlags src_access, VkPipelineStageFlags dst_stage,
                VkAccessFlags dst_access);

OwnedShaderModule make_shader_module(VkDevice device, std::span<const uint32_t> spirv, const std::string& name);

// One colour attachment (cleared, or loaded as the last pass left it in `final_layout`: an
// accumulation; left in `final_layout`) and a depth attachment (cleared, discarded), one subpass.
enum class ColorLoad { clear, load };
OwnedRenderPass make_render_pass(VkDevice device, VkFormat color, VkFormat depth, VkImageLayout final_layout,
                                 ColorLoad color_load = ColorLoad::clear);

// A framebuffer of `pass` over a colour and a depth view of `extent`.
OwnedFramebuffer make_framebuffer(VkDevice device, VkRenderPass pass, VkImageView color, VkImageView depth, VkExtent2D extent);

// Whether the device can sample `format` with linear filtering / render to it.
bool format_supports(VkPhysicalDevice device, VkFormat format, VkFormatFeatureFlags features);

}  // namespace btf::viewer
