// A thin RAII layer over the Vulkan C API for compute: a Context (instance, device, queue), device
// buffers, compute pipelines, command submission and timestamp queries. Library btf_vulkan (the
// viewer renders through the same Context); ComputePipeline::embedded, which needs the fitter's
// kernels, is in btf_compute.
//
// Contracts shared by everything here:
// - Every VkResult goes through btf::vk::check, which throws btf::Error naming the call, what it
//   was for and the result ("vkAllocateMemory (device buffer 'data', 12 MiB) failed:
//   VK_ERROR_OUT_OF_DEVICE_MEMORY").
// - Objects made from a Context (Buffer, ComputePipeline, CommandBuffer, DeviceTimer) keep a pointer
//   to its device state, which stays where it is when the Context object is moved; the Context must
//   outlive them. A moved-from object may only be destroyed or assigned to.
// - Not thread-safe: one thread uses a Context and its objects at a time (one command pool).
// - A wait for the device that runs past ContextOptions::fence_timeout is an error, not a hang (see
//   CommandBuffer::submit_and_wait for what it leaves behind).
// - Work is submitted and waited for synchronously (CommandBuffer::submit_and_wait); every
//   submission ends with a barrier that makes device writes visible to the host, so a download after
//   it needs nothing more.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <memory>
#include <optional>
#include <ranges>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <vulkan/vulkan.h>

#include "base/error.h"
#include "base/resources.h"

namespace btf::vk {

// The enumerator's name ("VK_ERROR_DEVICE_LOST"), or "VkResult(<n>)" for one this build does not know.
const char* result_name(VkResult result);

// The one check of every VkResult: throws btf::Error "<what...> failed: <result name>" unless the
// result is VK_SUCCESS. `what` (the call and what it was for) is only formatted on failure.
[[noreturn]] void fail_call(VkResult result, const std::string& what);
template <class... What>
void check(VkResult result, What&&... what) {
    if (result != VK_SUCCESS) fail_call(result, btf::cat(std::forward<What>(what)...));
}

// "1.3.230"
std::string format_version(uint32_t vulkan_version);
// "discrete GPU", "integrated GPU", "virtual GPU", "CPU", "other"
const char* device_type_name(VkPhysicalDeviceType type);

// One physical device as the loader lists it.
struct DeviceInfo {
    uint32_t index = 0;  // position in vkEnumeratePhysicalDevices: what "--device 1" names
    std::string name;
    VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
    std::string driver;  // driver name and info where the device reports them, else its version number
    uint32_t api_version = 0;
    bool usable = false;  // Vulkan 1.1 or later with a compute queue
    // "llvmpipe (LLVM 15.0.6, 256 bits): CPU, driver llvmpipe Mesa 22.3.6 (LLVM 15.0.6), Vulkan 1.3.230"
    std::string describe() const;
};

struct ContextOptions {
    // Which device: an index into the device list or a case-insensitive substring of its name. Empty:
    // $BTF_DEVICE, and where that is empty too, the first usable discrete GPU, else integrated, else
    // virtual, else CPU (lavapipe).
    std::string device;
    // Enables VK_LAYER_KHRONOS_validation with a messenger that counts and keeps its messages (and
    // prints each on stderr). Unset: on when $BTF_VALIDATION is 1. Where the layer is not installed this is said once on
    // stderr and the context goes on without it.
    std::optional<bool> validation;
    // Buffers use device-local memory with a staging copy even where memory is both device-local and
    // host-visible (to test the staging path on lavapipe).
    bool force_staging = false;
    // How long CommandBuffer::submit_and_wait waits before it turns the wait into an error.
    std::chrono::milliseconds fence_timeout{std::chrono::minutes(5)};
    // For rendering: the queue must support graphics as well as compute (throws naming the device
    // when it has no such queue family).
    bool graphics = false;
    // Extensions to enable (e.g. GLFW's surface extensions, VK_KHR_swapchain); throws naming any that
    // the loader or the device lacks.
    std::vector<std::string> instance_extensions;
    std::vector<std::string> device_extensions;
};

// The device that `options` (and $BTF_DEVICE) choose among `devices`, as an index into it. Throws
// btf::Error listing every device when the choice matches none, names an unusable one, or when
// there is no usable device. A name substring that matches several devices takes the one ranked
// first by type (discrete, integrated, virtual, CPU), then by index.
std::size_t choose_device(std::span<const DeviceInfo> devices, const ContextOptions& options);

namespace detail {
struct ContextState;  // defined in compute/vk/context_state.h
}

class Context {
public:
    explicit Context(const ContextOptions& options = {});
    ~Context();
    Context(Context&&) noexcept;
    Context& operator=(Context&&) noexcept;
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;

    // Every physical device the loader reports, in its order (a temporary instance, no validation).
    static std::vector<DeviceInfo> list_devices();

    const DeviceInfo& device_info() const;
    // The chosen device in one line (DeviceInfo::describe).
    std::string describe() const;

    VkInstance instance() const;
    VkPhysicalDevice physical_device() const;
    VkDevice device() const;
    VkQueue queue() const;
    uint32_t queue_family_index() const;
    const VkPhysicalDeviceLimits& limits() const;
    const VkPhysicalDeviceMemoryProperties& memory_properties() const;
    // 0 where the compute queue cannot write timestamps.
    uint32_t timestamp_valid_bits() const;

    bool validation_enabled() const;
    // Validation messages of error / warning severity since creation (or the last clear).
    std::size_t validation_error_count() const;
    std::size_t validation_warning_count() const;
    // Those messages, "error: <id>: <text>" / "warning: ...", oldest first (the first 1000 are kept).
    std::vector<std::string> validation_messages() const;
    void clear_validation_messages();

    // Records with `record`, submits and waits (one CommandBuffer); `what` names it in errors.
    void submit(const std::function<void(VkCommandBuffer)>& record, std::string_view what) const;

private:
    friend class Buffer;
    friend class ComputePipeline;
    friend class CommandBuffer;
    friend class DeviceTimer;
    std::unique_ptr<detail::ContextState> state_;
};

// The first memory type among `type_bits` with all of `required`, if any.
std::optional<uint32_t> find_memory_type(const VkPhysicalDeviceMemoryProperties& memory, uint32_t type_bits,
                                         VkMemoryPropertyFlags required);

// Where a barrier's writes come from or its reads go to.
enum class Stage { host, transfer, compute };
// A global memory barrier: writes by `from` (recorded before it) become visible to `to` (after it).
void barrier(VkCommandBuffer cmd, Stage from, Stage to);

template <class R>
concept TrivialContiguousRange = std::ranges::contiguous_range<R> && std::ranges::sized_range<R> &&
                                 std::is_trivially_copyable_v<std::ranges::range_value_t<R>>;

// A storage buffer on the device (usage storage, transfer source and destination, and any extra usage
// asked for, e.g. vertex or index). Where a memory
// type is both device-local and host-visible (lavapipe, unified memory, resizable BAR) it is mapped
// and copied to directly; otherwise it lives in device-local memory and transfers go through a
// temporary host-visible staging buffer, 64 MiB at a time. Transfers wait for completion.
class Buffer {
public:
    // `name` appears in errors. Throws btf::Error for size 0 or when allocation fails.
    Buffer(const Context& ctx, VkDeviceSize size, std::string name, VkBufferUsageFlags extra_usage = 0);
    ~Buffer();
    Buffer(Buffer&& other) noexcept;
    Buffer& operator=(Buffer&& other) noexcept;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;

    VkBuffer handle() const { return buffer_; }
    VkDeviceSize size() const { return size_; }
    VkBufferUsageFlags usage() const { return usage_; }
    const std::string& name() const { return name_; }
    // True when host transfers go straight to the buffer's memory (no staging copy).
    bool host_mapped() const { return kind_ == Kind::mapped_device; }

    // Copies bytes into / out of the buffer at a byte offset; throws when the range does not fit.
    void upload(std::span<const std::byte> bytes, VkDeviceSize offset = 0);
    void download(std::span<std::byte> bytes, VkDeviceSize offset = 0) const;

    template <TrivialContiguousRange R>
    void upload(const R& values, VkDeviceSize offset = 0) {
        upload(std::as_bytes(std::span(std::ranges::data(values), std::ranges::size(values))), offset);
    }
    template <TrivialContiguousRange R>
    void download(R&& values, VkDeviceSize offset = 0) const {
        download(std::as_writable_bytes(std::span(std::ranges::data(values), std::ranges::size(values))), offset);
    }
    template <class T>
        requires std::is_trivially_copyable_v<T>
    std::vector<T> download_vector(std::size_t count, VkDeviceSize offset = 0) const {
        std::vector<T> values(count);
        download(values, offset);
        return values;
    }

private:
    enum class Kind { mapped_device, device_only, staging };
    Buffer(const detail::ContextState& state, VkDeviceSize size, std::string name, Kind kind, VkBufferUsageFlags extra_usage = 0);
    bool allocate(VkMemoryPropertyFlags required, VkMemoryPropertyFlags preferred, bool may_fail);
    void check_range(VkDeviceSize offset, std::size_t bytes, const char* what) const;
    void release() noexcept;

    const detail::ContextState* state_ = nullptr;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    std::byte* mapped_ = nullptr;
    VkDeviceSize size_ = 0;
    VkBufferUsageFlags usage_ = 0;
    std::string name_;
    Kind kind_ = Kind::device_only;
};

struct GroupCount {
    uint32_t x = 1, y = 1, z = 1;
};

// A grid of at least `workgroups` workgroups for kernels that run one workgroup per item: x is at
// most limits.maxComputeWorkGroupCount[0] and the item of a workgroup is y * items_per_row + x
// (the last row may run past the end: the kernel skips item >= count). Throws when even the 2-D
// grid cannot hold that many.
struct WorkgroupGrid {
    GroupCount groups;
    uint32_t items_per_row = 0;
};
WorkgroupGrid workgroup_grid(uint64_t workgroups, const VkPhysicalDeviceLimits& limits);

// What binding i of a compute pipeline's set 0 is: a storage buffer, or a uniform texel buffer of
// `format` (a samplerBuffer / usamplerBuffer read with texelFetch) over a whole Buffer made with
// VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT. Why both: lavapipe loads a storage buffer at per-lane
// offsets one lane at a time (a loop with a branch per lane and component), a texel buffer as one
// vector gather, so a CPU device's kernel reads its per-sample inputs through texel buffers.
struct Binding {
    VkDescriptorType type = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
    VkFormat format = VK_FORMAT_UNDEFINED;  // uniform texel buffers: R32_UINT, R32_SFLOAT or R32G32B32A32_SFLOAT

    static Binding storage() { return {}; }
    static Binding texels(VkFormat format) { return {VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, format}; }
};

// A compute pipeline whose shader reads set 0, bindings 0..N-1 (storage buffers, or as `Binding`
// says), and an optional push-constant block, with one descriptor set of its own.
class ComputePipeline {
public:
    // `push_constant_bytes`: the size of the shader's push-constant block (a multiple of 4, 0 for
    // none). `name` appears in errors.
    // `specialization[i]` is the value of the shader's specialization constant with constant_id i
    // (32-bit each): compile-time constants chosen at pipeline creation, so the driver can unroll.
    ComputePipeline(const Context& ctx, std::string name, std::span<const uint32_t> spirv,
                    uint32_t storage_buffer_count, uint32_t push_constant_bytes,
                    std::span<const uint32_t> specialization = {});
    // The same with bindings of any kind. Throws when the device cannot read a texel format as a
    // uniform texel buffer.
    ComputePipeline(const Context& ctx, std::string name, std::span<const uint32_t> spirv, std::span<const Binding> bindings,
                    uint32_t push_constant_bytes, std::span<const uint32_t> specialization = {});
    // The same from a shader variant built into the library (shaders/CMakeLists.txt), named after it;
    // throws btf::Error listing the variants when there is none by that name. Defined in btf_compute
    // (kernels/embedded_pipeline.cpp), which links the kernels.
    static ComputePipeline embedded(const Context& ctx, std::string_view variant, uint32_t storage_buffer_count,
                                    uint32_t push_constant_bytes, std::span<const uint32_t> specialization = {});
    static ComputePipeline embedded(const Context& ctx, std::string_view variant, std::span<const Binding> bindings,
                                    uint32_t push_constant_bytes, std::span<const uint32_t> specialization = {});
    ~ComputePipeline();
    ComputePipeline(ComputePipeline&& other) noexcept;
    ComputePipeline& operator=(ComputePipeline&& other) noexcept;
    ComputePipeline(const ComputePipeline&) = delete;
    ComputePipeline& operator=(const ComputePipeline&) = delete;

    const std::string& name() const { return name_; }

    // Points bindings 0..N-1 at these buffers, in order (the whole of each; a texel buffer binding
    // through a view of the buffer's whole elements, which the pipeline owns until the next bind).
    // Not while a command buffer that uses the pipeline is pending (submissions here always
    // complete before returning). Throws when a buffer exceeds the device's range for its binding.
    void bind(std::initializer_list<std::reference_wrapper<const Buffer>> buffers);

    // Records binding the pipeline and its set, the push constants (exactly push_constant_bytes of
    // them) and the dispatch. Throws when buffers are not bound or a group count is 0 or over the
    // device's limit.
    void dispatch(VkCommandBuffer cmd, GroupCount groups, std::span<const std::byte> push_constants = {}) const;
    template <class P>
        requires std::is_trivially_copyable_v<P> && (!std::is_convertible_v<const P&, std::span<const std::byte>>)
    void dispatch(VkCommandBuffer cmd, GroupCount groups, const P& push_constants) const {
        dispatch(cmd, groups, std::as_bytes(std::span(&push_constants, 1)));
    }

private:
    void release() noexcept;
    void release_views() noexcept;

    const detail::ContextState* state_ = nullptr;
    std::string name_;
    std::vector<Binding> bindings_;
    std::vector<VkBufferView> views_;  // of the bound texel buffers
    uint32_t push_constant_bytes_ = 0;
    bool bound_ = false;
    VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;
    VkDescriptorPool pool_ = VK_NULL_HANDLE;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
};

// One primary command buffer with its fence, begun (one-time submit) on construction.
class CommandBuffer {
public:
    explicit CommandBuffer(const Context& ctx);
    ~CommandBuffer();
    CommandBuffer(const CommandBuffer&) = delete;
    CommandBuffer& operator=(const CommandBuffer&) = delete;

    VkCommandBuffer handle() const { return cmd_; }

    // Ends recording (after a barrier making every device write visible to the host), submits to the
    // context's queue and waits at most the context's fence timeout. Throws btf::Error naming `what`
    // when submission fails, the device is lost, or the wait times out. A timeout abandons the
    // Context: the work may still be running, so the Context and its objects no longer destroy
    // anything (the process's exit reclaims it) and refuse new work with an error. On success,
    // begins recording again, so the buffer can be reused.
    void submit_and_wait(std::string_view what);

private:
    friend class Context;
    friend class Buffer;
    explicit CommandBuffer(const detail::ContextState& state);

    const detail::ContextState* state_ = nullptr;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    bool pending_ = false;  // submitted and not known to be finished: must not be freed
};

// Times the commands recorded between start() and stop() on the device with two timestamp queries.
class DeviceTimer {
public:
    explicit DeviceTimer(const Context& ctx);
    ~DeviceTimer();
    DeviceTimer(const DeviceTimer&) = delete;
    DeviceTimer& operator=(const DeviceTimer&) = delete;

    // False where the queue has no timestamps (timestampValidBits == 0); start/stop then record nothing.
    bool supported() const { return pool_ != VK_NULL_HANDLE; }
    void start(VkCommandBuffer cmd);
    void stop(VkCommandBuffer cmd);
    // Milliseconds between start and stop, once the command buffer has completed; nullopt where
    // unsupported. Throws when start and stop were not both recorded.
    std::optional<double> milliseconds() const;

private:
    const detail::ContextState* state_ = nullptr;
    VkQueryPool pool_ = VK_NULL_HANDLE;
    bool started_ = false;
    bool stopped_ = false;
};

}  // namespace btf::vk
