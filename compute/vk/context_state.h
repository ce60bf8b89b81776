// Internal to compute/vk: the device state a Context owns and its objects point to. It lives on the
// heap so that its address (given to the debug messenger and kept by buffers and pipelines) stays
// the same when the Context is moved.
#pragma once

#include <chrono>
#include <cstddef>
#include <mutex>
#include <string>
#include <vector>

#include "vk/vulkan.h"

namespace btf::vk::detail {

// What the validation messenger reports; written from whichever thread the layer calls back on.
struct ValidationLog {
    static constexpr std::size_t kMaxKept = 1000;
    mutable std::mutex mutex;
    std::size_t errors = 0;
    std::size_t warnings = 0;
    std::vector<std::string> messages;
};

struct ContextState {
    VkInstance instance = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger = VK_NULL_HANDLE;
    PFN_vkDestroyDebugUtilsMessengerEXT destroy_messenger = nullptr;
    VkPhysicalDevice physical_device = VK_NULL_HANDLE;
    DeviceInfo info;
    VkPhysicalDeviceProperties properties{};
    VkPhysicalDeviceMemoryProperties memory{};
    uint32_t queue_family = 0;
    uint32_t timestamp_valid_bits = 0;
    VkDevice device = VK_NULL_HANDLE;
    VkQueue queue = VK_NULL_HANDLE;
    VkCommandPool command_pool = VK_NULL_HANDLE;
    bool validation = false;
    bool force_staging = false;
    std::chrono::milliseconds fence_timeout{0};
    ValidationLog log;
    // A wait timed out: the device may still be running that work, so from then on nothing is
    // destroyed under it (objects, the device and the instance are left to the process's exit)
    // and no new work is accepted.
    mutable bool abandoned = false;

    // Throws btf::Error when the context was abandoned.
    void require_usable() const;

    ContextState() = default;
    ContextState(const ContextState&) = delete;
    ContextState& operator=(const ContextState&) = delete;
    // Destroys whatever was created, device objects before the device, the device before the instance.
    ~ContextState();
};

}  // namespace btf::vk::detail
