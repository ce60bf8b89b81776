// The VkResult check, device listing and choice, and the Context (instance, validation, device,
// queue, command pool). Buffers, pipelines, command buffers and timers: device_objects.cpp.
#include "vk/vulkan.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <tuple>

#include "vk/context_state.h"
#include "base/parse.h"

namespace btf::vk {

const char* result_name(VkResult result) {
    switch (result) {
#define BTF_VK_RESULT(name) \
    case name:              \
        return #name;
        BTF_VK_RESULT(VK_SUCCESS)
        BTF_VK_RESULT(VK_NOT_READY)
        BTF_VK_RESULT(VK_TIMEOUT)
        BTF_VK_RESULT(VK_EVENT_SET)
        BTF_VK_RESULT(VK_EVENT_RESET)
        BTF_VK_RESULT(VK_INCOMPLETE)
        BTF_VK_RESULT(VK_ERROR_OUT_OF_HOST_MEMORY)
        BTF_VK_RESULT(VK_ERROR_OUT_OF_DEVICE_MEMORY)
        BTF_VK_RESULT(VK_ERROR_INITIALIZATION_FAILED)
        BTF_VK_RESULT(VK_ERROR_DEVICE_LOST)
        BTF_VK_RESULT(VK_ERROR_MEMORY_MAP_FAILED)
        BTF_VK_RESULT(VK_ERROR_LAYER_NOT_PRESENT)
        BTF_VK_RESULT(VK_ERROR_EXTENSION_NOT_PRESENT)
        BTF_VK_RESULT(VK_ERROR_FEATURE_NOT_PRESENT)
        BTF_VK_RESULT(VK_ERROR_INCOMPATIBLE_DRIVER)
        BTF_VK_RESULT(VK_ERROR_TOO_MANY_OBJECTS)
        BTF_VK_RESULT(VK_ERROR_FORMAT_NOT_SUPPORTED)
        BTF_VK_RESULT(VK_ERROR_FRAGMENTED_POOL)
        BTF_VK_RESULT(VK_ERROR_UNKNOWN)
        BTF_VK_RESULT(VK_ERROR_OUT_OF_POOL_MEMORY)
        BTF_VK_RESULT(VK_ERROR_INVALID_EXTERNAL_HANDLE)
        BTF_VK_RESULT(VK_ERROR_FRAGMENTATION)
        BTF_VK_RESULT(VK_ERROR_INVALID_OPAQUE_CAPTURE_ADDRESS)
        BTF_VK_RESULT(VK_PIPELINE_COMPILE_REQUIRED)
        BTF_VK_RESULT(VK_ERROR_SURFACE_LOST_KHR)
        BTF_VK_RESULT(VK_ERROR_NATIVE_WINDOW_IN_USE_KHR)
        BTF_VK_RESULT(VK_SUBOPTIMAL_KHR)
        BTF_VK_RESULT(VK_ERROR_OUT_OF_DATE_KHR)
        BTF_VK_RESULT(VK_ERROR_INCOMPATIBLE_DISPLAY_KHR)
        BTF_VK_RESULT(VK_ERROR_VALIDATION_FAILED_EXT)
        BTF_VK_RESULT(VK_ERROR_INVALID_SHADER_NV)
        BTF_VK_RESULT(VK_ERROR_NOT_PERMITTED_KHR)
        BTF_VK_RESULT(VK_ERROR_FULL_SCREEN_EXCLUSIVE_MODE_LOST_EXT)
        BTF_VK_RESULT(VK_THREAD_IDLE_KHR)
        BTF_VK_RESULT(VK_THREAD_DONE_KHR)
        BTF_VK_RESULT(VK_OPERATION_DEFERRED_KHR)
        BTF_VK_RESULT(VK_OPERATION_NOT_DEFERRED_KHR)
        BTF_VK_RESULT(VK_ERROR_COMPRESSION_EXHAUSTED_EXT)
#undef BTF_VK_RESULT
        default:
            break;
    }
    // Only reached for results newer than these headers; one buffer per thread keeps it printable.
    thread_local char unknown[32];
    std::snprintf(unknown, sizeof unknown, "VkResult(%d)", static_cast<int>(result));
    return unknown;
}

void fail_call(VkResult result, const std::string& what) {
    fail(what, " failed: ", result_name(result));
}

std::string format_version(uint32_t v) {
    return cat(VK_API_VERSION_MAJOR(v), ".", VK_API_VERSION_MINOR(v), ".", VK_API_VERSION_PATCH(v));
}

const char* device_type_name(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU";
        default: return "other";
    }
}

std::string DeviceInfo::describe() const {
    std::string text = cat(name, ": ", device_type_name(type), ", driver ", driver, ", Vulkan ", format_version(api_version));
    if (!usable) text += " (not usable here: needs Vulkan 1.1 and a compute queue)";
    return text;
}

namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";
constexpr uint32_t kInstanceApiVersion = VK_API_VERSION_1_3;  // the most we may use; the device may offer less

std::string env(const char* name) {
    const char* value = std::getenv(name);
    return value ? value : "";
}

// The two-call enumeration idiom, repeated while the count changes underneath (VK_INCOMPLETE).
template <class T, class Enumerate>
std::vector<T> enumerate(const char* call, Enumerate&& enumerate_into) {
    for (;;) {
        uint32_t count = 0;
        check(enumerate_into(&count, static_cast<T*>(nullptr)), call);
        std::vector<T> items(count);
        const VkResult result = enumerate_into(&count, items.data());
        if (result == VK_INCOMPLETE) continue;
        check(result, call);
        items.resize(count);
        return items;
    }
}

std::vector<VkPhysicalDevice> physical_devices(VkInstance instance) {
    return enumerate<VkPhysicalDevice>("vkEnumeratePhysicalDevices", [&](uint32_t* n, VkPhysicalDevice* out) {
        return vkEnumeratePhysicalDevices(instance, n, out);
    });
}

bool validation_layer_installed() {
    const auto layers = enumerate<VkLayerProperties>(
        "vkEnumerateInstanceLayerProperties", [](uint32_t* n, VkLayerProperties* out) { return vkEnumerateInstanceLayerProperties(n, out); });
    return std::any_of(layers.begin(), layers.end(),
                       [](const VkLayerProperties& l) { return std::string_view(l.layerName) == kValidationLayer; });
}

bool has_device_extension(VkPhysicalDevice device, std::string_view extension) {
    const auto extensions = enumerate<VkExtensionProperties>(
        "vkEnumerateDeviceExtensionProperties", [&](uint32_t* n, VkExtensionProperties* out) {
            return vkEnumerateDeviceExtensionProperties(device, nullptr, n, out);
        });
    return std::any_of(extensions.begin(), extensions.end(),
                       [&](const VkExtensionProperties& e) { return e.extensionName == extension; });
}

struct QueueChoice {
    uint32_t family = 0;
    uint32_t timestamp_valid_bits = 0;
};

// A queue family with compute (and graphics where asked), preferring one that can write timestamps;
// the lowest index among equals.
std::optional<QueueChoice> compute_queue_family(VkPhysicalDevice device, bool graphics = false) {
    uint32_t count = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(device, &count, nullptr);
    std::vector<VkQueueFamilyProperties> families(count);
    vkGetPhysicalDeviceQueueFamilyProperties(device, &count, families.data());
    const VkQueueFlags needed = VK_QUEUE_COMPUTE_BIT | (graphics ? VK_QUEUE_GRAPHICS_BIT : 0);
    std::optional<QueueChoice> best;
    for (uint32_t i = 0; i < count; ++i) {
        if ((families[i].queueFlags & needed) != needed || families[i].queueCount == 0) continue;
        if (!best || (best->timestamp_valid_bits == 0 && families[i].timestampValidBits > 0))
            best = QueueChoice{i, families[i].timestampValidBits};
    }
    return best;
}

DeviceInfo describe_device(VkPhysicalDevice device, uint32_t index) {
    VkPhysicalDeviceProperties properties{};
    vkGetPhysicalDeviceProperties(device, &properties);
    DeviceInfo info;
    info.index = index;
    info.name = properties.deviceName;
    info.type = properties.deviceType;
    info.api_version = properties.apiVersion;
    if (properties.apiVersion >= VK_API_VERSION_1_2 || has_device_extension(device, VK_KHR_DRIVER_PROPERTIES_EXTENSION_NAME)) {
        VkPhysicalDeviceDriverProperties driver{};
        driver.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES;
        VkPhysicalDeviceProperties2 properties2{};
        properties2.sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2;
        properties2.pNext = &driver;
        vkGetPhysicalDeviceProperties2(device, &properties2);
        info.driver = cat(driver.driverName, " ", driver.driverInfo);
    } else {
        info.driver = cat("version 0x", std::hex, properties.driverVersion);
    }
    info.usable = properties.apiVersion >= VK_API_VERSION_1_1 && compute_queue_family(device).has_value();
    return info;
}

std::vector<DeviceInfo> describe_devices(std::span<const VkPhysicalDevice> devices) {
    std::vector<DeviceInfo> infos;
    for (std::size_t i = 0; i < devices.size(); ++i) infos.push_back(describe_device(devices[i], static_cast<uint32_t>(i)));
    return infos;
}

VKAPI_ATTR VkBool32 VKAPI_CALL on_validation_message(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                     VkDebugUtilsMessageTypeFlagsEXT /*types*/,
                                                     const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
    try {  // an exception must not cross the layer's C frames
        auto& log = *static_cast<detail::ValidationLog*>(user);
        const bool error = (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) != 0;
        std::string message = cat(error ? "error: " : "warning: ", data->pMessageIdName ? data->pMessageIdName : "(no id)",
                                  ": ", data->pMessage ? data->pMessage : "");
        std::fprintf(stderr, "btf: Vulkan validation %s\n", message.c_str());
        const std::lock_guard lock(log.mutex);
        ++(error ? log.errors : log.warnings);
        if (log.messages.size() < detail::ValidationLog::kMaxKept) log.messages.push_back(std::move(message));
    } catch (...) {
    }
    return VK_FALSE;  // the call goes on, as the layer's default
}

VkDebugUtilsMessengerCreateInfoEXT messenger_create_info(detail::ValidationLog* log) {
    VkDebugUtilsMessengerCreateInfoEXT info{};
    info.sType = VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT;
    info.messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
    // Not GENERAL: that is the loader's chatter about drivers, not our use of the API.
    info.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
    info.pfnUserCallback = on_validation_message;
    info.pUserData = log;
    return info;
}

// With `messenger` (validation on), the layer and VK_EXT_debug_utils are enabled and the messenger
// also watches instance creation and destruction. `wanted` extensions are enabled too.
VkInstance create_instance(const VkDebugUtilsMessengerCreateInfoEXT* messenger, std::span<const std::string> wanted = {}) {
    uint32_t loader_version = VK_API_VERSION_1_0;
    check(vkEnumerateInstanceVersion(&loader_version), "vkEnumerateInstanceVersion");
    require(loader_version >= VK_API_VERSION_1_1, "the Vulkan loader supports Vulkan ", format_version(loader_version),
            " only; Vulkan 1.1 or later is needed");
    VkApplicationInfo app{};
    app.sType = VK_STRUCTURE_TYPE_APPLICATION_INFO;
    app.pApplicationName = "btf";
    app.applicationVersion = VK_MAKE_API_VERSION(0, 0, 1, 0);
    app.pEngineName = "btf";
    app.apiVersion = kInstanceApiVersion;
    const char* layers[] = {kValidationLayer};
    std::vector<const char*> extensions;
    if (messenger) extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    if (!wanted.empty()) {
        const auto available = enumerate<VkExtensionProperties>(
            "vkEnumerateInstanceExtensionProperties", [](uint32_t* n, VkExtensionProperties* out) {
                return vkEnumerateInstanceExtensionProperties(nullptr, n, out);
            });
        for (const std::string& name : wanted) {
            require(std::any_of(available.begin(), available.end(),
                                [&](const VkExtensionProperties& e) { return e.extensionName == name; }),
                    "the Vulkan loader lacks the instance extension ", name);
            extensions.push_back(name.c_str());
        }
    }
    VkInstanceCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO;
    info.pNext = messenger;
    info.pApplicationInfo = &app;
    if (messenger) {
        info.enabledLayerCount = 1;
        info.ppEnabledLayerNames = layers;
    }
    info.enabledExtensionCount = static_cast<uint32_t>(extensions.size());
    info.ppEnabledExtensionNames = extensions.data();
    VkInstance instance = VK_NULL_HANDLE;
    check(vkCreateInstance(&info, nullptr, &instance), "vkCreateInstance", messenger ? " (with validation)" : "");
    return instance;
}

int type_rank(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
        default: return 4;
    }
}

std::string device_listing(std::span<const DeviceInfo> devices) {
    std::string text = "available devices:";
    for (std::size_t i = 0; i < devices.size(); ++i) text += cat("\n  ", i, ": ", devices[i].describe());
    return text;
}

}  // namespace

std::size_t choose_device(std::span<const DeviceInfo> devices, const ContextOptions& options) {
    require(!devices.empty(), "no Vulkan device found (is a Vulkan driver installed? Mesa's CPU driver lavapipe is in "
                              "the mesa-vulkan-drivers package)");
    const bool from_option = !options.device.empty();
    const std::string choice = from_option ? options.device : env("BTF_DEVICE");
    const std::string source = from_option ? "the device option" : "BTF_DEVICE";

    // The usable device ranked first among those `accept` takes.
    auto best = [&](auto&& accept) -> std::optional<std::size_t> {
        std::optional<std::size_t> chosen;
        for (std::size_t i = 0; i < devices.size(); ++i) {
            if (!devices[i].usable || !accept(devices[i])) continue;
            if (!chosen || type_rank(devices[i].type) < type_rank(devices[*chosen].type)) chosen = i;
        }
        return chosen;
    };

    if (choice.empty()) {
        const auto chosen = best([](const DeviceInfo&) { return true; });
        require(chosen.has_value(), "no usable Vulkan device (Vulkan 1.1 with a compute queue is needed); ", device_listing(devices));
        return *chosen;
    }
    if (std::all_of(choice.begin(), choice.end(), [](unsigned char c) { return std::isdigit(c) != 0; })) {
        const std::size_t index = choice.size() <= 9 ? std::stoul(choice) : devices.size();
        require(index < devices.size(), "device index ", choice, " (from ", source, ") is out of range; ", device_listing(devices));
        require(devices[index].usable, "device ", index, " (from ", source, ") is not usable; ", device_listing(devices));
        return index;
    }
    const std::string needle = ascii_lower(choice);
    const auto chosen = best([&](const DeviceInfo& d) { return ascii_lower(d.name).find(needle) != std::string::npos; });
    require(chosen.has_value(), "device choice '", choice, "' (from ", source, ") matches no usable Vulkan device; ",
            device_listing(devices));
    return *chosen;
}

void detail::ContextState::require_usable() const {
    require(!abandoned, "this Vulkan context timed out waiting for the device earlier and takes no more work");
}

detail::ContextState::~ContextState() {
    // The messenger points to this object: it goes in any case (it is an instance object, unused by
    // work on the device).
    if (messenger && destroy_messenger) destroy_messenger(instance, messenger, nullptr);
    if (abandoned) return;
    if (device) {
        vkDeviceWaitIdle(device);  // nothing should be pending; if something is, let it finish first
        if (command_pool) vkDestroyCommandPool(device, command_pool, nullptr);
        vkDestroyDevice(device, nullptr);
    }
    if (instance) vkDestroyInstance(instance, nullptr);
}

Context::Context(const ContextOptions& options) : state_(std::make_unique<detail::ContextState>()) {
    auto& s = *state_;
    s.force_staging = options.force_staging;
    s.fence_timeout = options.fence_timeout;

    s.validation = options.validation.value_or(env("BTF_VALIDATION") == "1");
    if (s.validation && !validation_layer_installed()) {
        static std::once_flag said;
        std::call_once(said, [] {
            std::fprintf(stderr, "btf: Vulkan validation was asked for but %s is not installed (Debian: "
                                 "vulkan-validationlayers); going on without it\n", kValidationLayer);
        });
        s.validation = false;
    }
    const auto messenger_info = messenger_create_info(&s.log);
    s.instance = create_instance(s.validation ? &messenger_info : nullptr, options.instance_extensions);
    if (s.validation) {
        auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(s.instance, "vkCreateDebugUtilsMessengerEXT"));
        s.destroy_messenger = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(s.instance, "vkDestroyDebugUtilsMessengerEXT"));
        require(create && s.destroy_messenger, "VK_EXT_debug_utils is enabled but its functions are missing");
        check(create(s.instance, &messenger_info, nullptr, &s.messenger), "vkCreateDebugUtilsMessengerEXT");
    }

    const auto physical = physical_devices(s.instance);
    const auto infos = describe_devices(physical);
    const std::size_t chosen = choose_device(infos, options);
    s.physical_device = physical[chosen];
    s.info = infos[chosen];
    vkGetPhysicalDeviceProperties(s.physical_device, &s.properties);
    vkGetPhysicalDeviceMemoryProperties(s.physical_device, &s.memory);
    // A usable device has a compute queue: only the graphics requirement can fail here.
    const auto queue = compute_queue_family(s.physical_device, options.graphics);
    require(queue.has_value(), "device ", s.info.name, " has no queue family with both graphics and compute");
    s.queue_family = queue->family;
    s.timestamp_valid_bits = queue->timestamp_valid_bits;

    const float priority = 1.0f;
    VkDeviceQueueCreateInfo queue_info{};
    queue_info.sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO;
    queue_info.queueFamilyIndex = s.queue_family;
    queue_info.queueCount = 1;
    queue_info.pQueuePriorities = &priority;
    VkDeviceCreateInfo device_info{};
    device_info.sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO;
    device_info.queueCreateInfoCount = 1;
    device_info.pQueueCreateInfos = &queue_info;
    std::vector<const char*> device_extensions;
    for (const std::string& name : options.device_extensions) {
        require(has_device_extension(s.physical_device, name), "device ", s.info.name, " lacks the extension ", name);
        device_extensions.push_back(name.c_str());
    }
    device_info.enabledExtensionCount = static_cast<uint32_t>(device_extensions.size());
    device_info.ppEnabledExtensionNames = device_extensions.data();
    check(vkCreateDevice(s.physical_device, &device_info, nullptr, &s.device), "vkCreateDevice (", s.info.name, ")");
    vkGetDeviceQueue(s.device, s.queue_family, 0, &s.queue);

    VkCommandPoolCreateInfo pool_info{};

    pool_info.sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO;
    pool_info.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;  // command buffers are re-recorded
    pool_info.queueFamilyIndex = s.queue_family;
    check(vkCreateCommandPool(s.device, &pool_info, nullptr, &s.command_pool), "vkCreateCommandPool");
}

Context::~Context() = default;
Context::Context(Context&&) noexcept = default;
Context& Context::operator=(Context&&) noexcept = default;

std::vector<DeviceInfo> Context::list_devices() {
    const std::unique_ptr<std::remove_pointer_t<VkInstance>, void (*)(VkInstance)> instance(
        create_instance(nullptr), [](VkInstance i) { vkDestroyInstance(i, nullptr); });
    return describe_devices(physical_devices(instance.get()));
}

const DeviceInfo& Context::device_info() const { return state_->info; }
std::string Context::describe() const { return state_->info.describe(); }
VkInstance Context::instance() const { return state_->instance; }
VkPhysicalDevice Context::physical_device() const { return state_->physical_device; }
VkDevice Context::device() const { return state_->device; }
VkQueue Context::queue() const { return state_->queue; }
uint32_t Context::queue_family_index() const { return state_->queue_family; }
const VkPhysicalDeviceLimits& Context::limits() const { return state_->properties.limits; }
const VkPhysicalDeviceMemoryProperties& Context::memory_properties() const { return state_->memory; }
uint32_t Context::timestamp_valid_bits() const { return state_->timestamp_valid_bits; }
bool Context::validation_enabled() const { return state_->validation; }

std::size_t Context::validation_error_count() const {
    const std::lock_guard lock(state_->log.mutex);
    return state_->log.errors;
}

std::size_t Context::validation_warning_count() const {
    const std::lock_guard lock(state_->log.mutex);
    return state_->log.warnings;
}

std::vector<std::string> Context::validation_messages() const {
    const std::lock_guard lock(state_->log.mutex);
    return state_->log.messages;
}

void Context::clear_validation_messages() {
    const std::lock_guard lock(state_->log.mutex);
    state_->log.errors = 0;
    state_->log.warnings = 0;
    state_->log.messages.clear();
}

void Context::submit(const std::function<void(VkCommandBuffer)>& record, std::string_view what) const {
    CommandBuffer cmd(*state_);
    record(cmd.handle());
    cmd.submit_and_wait(what);
}

}  // namespace btf::vk
