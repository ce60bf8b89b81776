// Buffers, compute pipelines, command buffers, barriers and timestamp timers (see vulkan.h).
#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "vk/context_state.h"
#include "vk/vulkan.h"

namespace btf::vk {

namespace {

// Staging transfers go in pieces of at most this much, so that a large upload does not need a
// second allocation of its whole size in host-visible memory.
constexpr VkDeviceSize kStagingChunk = VkDeviceSize{64} << 20;

VkPipelineStageFlags stage_flags(Stage s) {
    switch (s) {
        case Stage::host: return VK_PIPELINE_STAGE_HOST_BIT;
        case Stage::transfer: return VK_PIPELINE_STAGE_TRANSFER_BIT;
        case Stage::compute: return VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT;
    }
    return VK_PIPELINE_STAGE_ALL_COMMANDS_BIT;
}

VkAccessFlags write_access(Stage s) {
    switch (s) {
        case Stage::host: return VK_ACCESS_HOST_WRITE_BIT;
        case Stage::transfer: return VK_ACCESS_TRANSFER_WRITE_BIT;
        case Stage::compute: return VK_ACCESS_SHADER_WRITE_BIT;
    }
    return VK_ACCESS_MEMORY_WRITE_BIT;
}

// Reads and writes: a barrier also orders the later stage's writes after the earlier ones.
VkAccessFlags access(Stage s) {
    switch (s) {
        case Stage::host: return VK_ACCESS_HOST_READ_BIT | VK_ACCESS_HOST_WRITE_BIT;
        case Stage::transfer: return VK_ACCESS_TRANSFER_READ_BIT | VK_ACCESS_TRANSFER_WRITE_BIT;
        case Stage::compute: return VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT;
    }
    return VK_ACCESS_MEMORY_READ_BIT | VK_ACCESS_MEMORY_WRITE_BIT;
}

void memory_barrier(VkCommandBuffer cmd, VkPipelineStageFlags src_stage, VkAccessFlags src_access,
                    VkPipelineStageFlags dst_stage, VkAccessFlags dst_access) {
    VkMemoryBarrier b{VK_STRUCTURE_TYPE_MEMORY_BARRIER, nullptr, src_access, dst_access};
    vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 1, &b, 0, nullptr, 0, nullptr);
}

}  // namespace

std::optional<uint32_t> find_memory_type(const VkPhysicalDeviceMemoryProperties& memory, uint32_t type_bits,
                                         VkMemoryPropertyFlags required) {
    for (uint32_t i = 0; i < memory.memoryTypeCount; ++i)
        if ((type_bits & (1u << i)) != 0 && (memory.memoryTypes[i].propertyFlags & required) == required) return i;
    return std::nullopt;
}

void barrier(VkCommandBuffer cmd, Stage from, Stage to) {
    memory_barrier(cmd, stage_flags(from), write_access(from), stage_flags(to), access(to));
}

// ---------------------------------------------------------------------------------------------------------------
// Buffer

Buffer::Buffer(const Context& ctx, VkDeviceSize size, std::string name, VkBufferUsageFlags extra_usage)
    : Buffer(*ctx.state_, size, std::move(name), ctx.state_->force_staging ? Kind::device_only : Kind::mapped_device,
             extra_usage) {}

Buffer::Buffer(const detail::ContextState& state, VkDeviceSize size, std::string name, Kind kind, VkBufferUsageFlags extra_usage)
    : state_(&state), size_(size), name_(std::move(name)), kind_(kind) {
    state.require_usable();
    require(size > 0, "device buffer '", name_, "': size 0 requested (a Vulkan buffer holds at least one byte)");
    VkBufferCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO;
    info.size = size;
    info.usage = VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    if (kind != Kind::staging) info.usage |= VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | extra_usage;
    usage_ = info.usage;
    info.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    check(vkCreateBuffer(state.device, &info, nullptr, &buffer_), "vkCreateBuffer (", kind == Kind::staging ? "staging" : "device",
          " buffer '", name_, "', ", format_bytes(size_), ")");
    try {
        constexpr VkMemoryPropertyFlags host = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
        switch (kind) {
            case Kind::mapped_device:
                // Mappable device memory may be a small heap (a 256 MiB BAR): fall back to staging.
                if (allocate(VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | host, 0, true)) break;
                kind_ = Kind::device_only;
                allocate(VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0, false);
                break;
            case Kind::device_only: allocate(VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, 0, false); break;
            case Kind::staging: allocate(host, VK_MEMORY_PROPERTY_HOST_CACHED_BIT, false); break;  // cached: fast reads back
        }
    } catch (...) {
        release();
        throw;
    }
}

// Allocates and binds memory with the `required` properties (and `preferred` ones where a type has
// them), mapping it when host-visible. With may_fail, a missing type or an out-of-device-memory
// allocation returns false instead of throwing.
bool Buffer::allocate(VkMemoryPropertyFlags required, VkMemoryPropertyFlags preferred, bool may_fail) {
    const auto what = [&] {
        return cat(kind_ == Kind::staging ? "staging" : "device", " buffer '", name_, "', ", format_bytes(size_));
    };
    VkMemoryRequirements requirements{};
    vkGetBufferMemoryRequirements(state_->device, buffer_, &requirements);
    auto type = find_memory_type(state_->memory, requirements.memoryTypeBits, required | preferred);
    if (!type && preferred != 0) type = find_memory_type(state_->memory, requirements.memoryTypeBits, required);
    if (!type) {
        if (may_fail) return false;
        fail(what(), ": the device has no memory type with properties 0x", std::hex, required, " for it");
    }
    VkMemoryAllocateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO;
    info.allocationSize = requirements.size;
    info.memoryTypeIndex = *type;
    const VkResult result = vkAllocateMemory(state_->device, &info, nullptr, &memory_);
    if (may_fail && result == VK_ERROR_OUT_OF_DEVICE_MEMORY) return false;
    check(result, "vkAllocateMemory (", what(), ")");
    check(vkBindBufferMemory(state_->device, buffer_, memory_, 0), "vkBindBufferMemory (", what(), ")");
    if ((required & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT) != 0) {
        void* pointer = nullptr;
        check(vkMapMemory(state_->device, memory_, 0, VK_WHOLE_SIZE, 0, &pointer), "vkMapMemory (", what(), ")");
        mapped_ = static_cast<std::byte*>(pointer);
    }
    return true;
}

void Buffer::release() noexcept {
    if (!state_) return;
    if (!state_->abandoned) {
        if (buffer_) vkDestroyBuffer(state_->device, buffer_, nullptr);
        if (memory_) vkFreeMemory(state_->device, memory_, nullptr);  // also unmaps
    }
    buffer_ = VK_NULL_HANDLE;
    memory_ = VK_NULL_HANDLE;
    mapped_ = nullptr;
}

Buffer::~Buffer() { release(); }

Buffer::Buffer(Buffer&& other) noexcept
    : state_(std::exchange(other.state_, nullptr)),
      buffer_(std::exchange(other.buffer_, VK_NULL_HANDLE)),
      memory_(std::exchange(other.memory_, VK_NULL_HANDLE)),
      mapped_(std::exchange(other.mapped_, nullptr)),
      size_(std::exchange(other.size_, 0)),
      name_(std::move(other.name_)),
      kind_(other.kind_) {}

Buffer& Buffer::operator=(Buffer&& other) noexcept {
    if (this != &other) {
        release();
        state_ = std::exchange(other.state_, nullptr);
        buffer_ = std::exchange(other.buffer_, VK_NULL_HANDLE);
        memory_ = std::exchange(other.memory_, VK_NULL_HANDLE);
        mapped_ = std::exchange(other.mapped_, nullptr);
        size_ = std::exchange(other.size_, 0);
        name_ = std::move(other.name_);
        kind_ = other.kind_;
    }
    return *this;
}

void Buffer::check_range(VkDeviceSize offset, std::size_t bytes, const char* what) const {
    require(buffer_ != VK_NULL_HANDLE, "device buffer '", name_, "': ", what, " on a moved-from buffer");
    state_->require_usable();
    require(offset <= size_ && bytes <= size_ - offset, "device buffer '", name_, "' (", format_bytes(size_), "): ", what,
            " of ", bytes, " bytes at offset ", offset, " runs past its end");
}

void Buffer::upload(std::span<const std::byte> bytes, VkDeviceSize offset) {
    check_range(offset, bytes.size(), "upload");
    if (bytes.empty()) return;
    if (mapped_) {  // coherent memory: the next submission sees the writes
        std::memcpy(mapped_ + offset, bytes.data(), bytes.size());
        return;
    }
    Buffer staging(*state_, std::min<VkDeviceSize>(bytes.size(), kStagingChunk), name_ + " (staging)", Kind::staging);
    CommandBuffer cmd(*state_);
    for (std::size_t done = 0; done < bytes.size(); done += staging.size_) {
        const auto n = std::min<std::size_t>(bytes.size() - done, staging.size_);
        std::memcpy(staging.mapped_, bytes.data() + done, n);
        barrier(cmd.handle(), Stage::compute, Stage::transfer);  // after earlier dispatches' use of this range
        const VkBufferCopy region{0, offset + done, n};
        vkCmdCopyBuffer(cmd.handle(), staging.buffer_, buffer_, 1, &region);
        barrier(cmd.handle(), Stage::transfer, Stage::compute);
        cmd.submit_and_wait(cat("upload to device buffer '", name_, "'"));
    }
}

void Buffer::download(std::span<std::byte> bytes, VkDeviceSize offset) const {
    check_range(offset, bytes.size(), "download");
    if (bytes.empty()) return;
    if (mapped_) {  // every submission ends with a barrier to the host, and was waited for
        std::memcpy(bytes.data(), mapped_ + offset, bytes.size());
        return;
    }
    Buffer staging(*state_, std::min<VkDeviceSize>(bytes.size(), kStagingChunk), name_ + " (staging)", Kind::staging);
    CommandBuffer cmd(*state_);
    for (std::size_t done = 0; done < bytes.size(); done += staging.size_) {
        const auto n = std::min<std::size_t>(bytes.size() - done, staging.size_);
        barrier(cmd.handle(), Stage::compute, Stage::transfer);
        const VkBufferCopy region{offset + done, 0, n};
        vkCmdCopyBuffer(cmd.handle(), buffer_, staging.buffer_, 1, &region);
        cmd.submit_and_wait(cat("download from device buffer '", name_, "'"));
        std::memcpy(bytes.data() + done, staging.mapped_, n);
    }
}

// ---------------------------------------------------------------------------------------------------------------
// Workgroup grids and compute pipelines

WorkgroupGrid workgroup_grid(uint64_t workgroups, const VkPhysicalDeviceLimits& limits) {
    require(workgroups > 0, "a dispatch of 0 workgroups was asked for");
    const uint64_t max_x = limits.maxComputeWorkGroupCount[0];
    const uint64_t max_y = limits.maxComputeWorkGroupCount[1];
    const uint64_t per_row = std::min(workgroups, max_x);
    const uint64_t rows = (workgroups + per_row - 1) / per_row;
    require(rows <= max_y, workgroups, " workgroups do not fit the device's grid of ", max_x, " x ", max_y);
    WorkgroupGrid grid;
    grid.groups = GroupCount{static_cast<uint32_t>(per_row), static_cast<uint32_t>(rows), 1};
    grid.items_per_row = static_cast<uint32_t>(per_row);
    return grid;
}

namespace {

std::vector<Binding> storage_bindings(uint32_t count) { return std::vector<Binding>(count, Binding::storage()); }

// Bytes per element of the texel formats a Binding may name.
VkDeviceSize texel_bytes(VkFormat format) {
    switch (format) {
        case VK_FORMAT_R32_UINT:
        case VK_FORMAT_R32_SFLOAT: return 4;
        case VK_FORMAT_R32G32B32A32_SFLOAT: return 16;
        default: fail("texel buffer format ", int(format), " is not one of R32_UINT, R32_SFLOAT, R32G32B32A32_SFLOAT");
    }
}

}  // namespace

ComputePipeline::ComputePipeline(const Context& ctx, std::string name, std::span<const uint32_t> spirv,
                                 uint32_t storage_buffer_count, uint32_t push_constant_bytes,
                                 std::span<const uint32_t> specialization)
    : ComputePipeline(ctx, std::move(name), spirv, storage_bindings(storage_buffer_count), push_constant_bytes,
                      specialization) {}

ComputePipeline::ComputePipeline(const Context& ctx, std::string name, std::span<const uint32_t> spirv,
                                 std::span<const Binding> bindings, uint32_t push_constant_bytes,
                                 std::span<const uint32_t> specialization)
    : state_(ctx.state_.get()),
      name_(std::move(name)),
      bindings_(bindings.begin(), bindings.end()),
      push_constant_bytes_(push_constant_bytes) {
    state_->require_usable();
    const VkPhysicalDeviceLimits& limits = state_->properties.limits;
    constexpr uint32_t kSpirvMagic = 0x07230203;
    require(!spirv.empty() && spirv[0] == kSpirvMagic, "compute pipeline '", name_, "': the shader code is not SPIR-V");
    require(push_constant_bytes % 4 == 0 && push_constant_bytes <= limits.maxPushConstantsSize, "compute pipeline '", name_,
            "': ", push_constant_bytes, " bytes of push constants (a multiple of 4 up to ", limits.maxPushConstantsSize,
            " is possible here)");
    uint32_t storage_count = 0, texel_count = 0;
    for (const Binding& binding : bindings_) {
        if (binding.type == VK_DESCRIPTOR_TYPE_STORAGE_BUFFER) {
            ++storage_count;
            continue;
        }
        require(binding.type == VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, "compute pipeline '", name_,
                "': a binding is neither a storage buffer nor a uniform texel buffer");
        texel_bytes(binding.format);
        VkFormatProperties properties{};
        vkGetPhysicalDeviceFormatProperties(state_->physical_device, binding.format, &properties);
        require(properties.bufferFeatures & VK_FORMAT_FEATURE_UNIFORM_TEXEL_BUFFER_BIT, "compute pipeline '", name_,
                "': the device cannot read format ", int(binding.format), " as a uniform texel buffer");
        ++texel_count;
    }
    require(storage_count <= limits.maxPerStageDescriptorStorageBuffers, "compute pipeline '", name_, "': ", storage_count,
            " storage buffers (the device allows ", limits.maxPerStageDescriptorStorageBuffers, ")");
    require(texel_count <= limits.maxPerStageDescriptorSampledImages, "compute pipeline '", name_, "': ", texel_count,
            " uniform texel buffers (the device allows ", limits.maxPerStageDescriptorSampledImages, ")");
    const uint32_t binding_count = static_cast<uint32_t>(bindings_.size());
    const VkDevice device = state_->device;
    VkShaderModule module = VK_NULL_HANDLE;
    try {
        std::vector<VkDescriptorSetLayoutBinding> layout_bindings(binding_count);
        for (uint32_t i = 0; i < binding_count; ++i)
            layout_bindings[i] = {i, bindings_[i].type, 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr};
        VkDescriptorSetLayoutCreateInfo set_info{};
        set_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
        set_info.bindingCount = binding_count;
        set_info.pBindings = layout_bindings.data();
        check(vkCreateDescriptorSetLayout(device, &set_info, nullptr, &set_layout_), "vkCreateDescriptorSetLayout (", name_, ")");

        const VkPushConstantRange push_range{VK_SHADER_STAGE_COMPUTE_BIT, 0, push_constant_bytes};
        VkPipelineLayoutCreateInfo layout_info{};
        layout_info.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
        layout_info.setLayoutCount = 1;
        layout_info.pSetLayouts = &set_layout_;
        layout_info.pushConstantRangeCount = push_constant_bytes > 0 ? 1 : 0;
        layout_info.pPushConstantRanges = &push_range;
        check(vkCreatePipelineLayout(device, &layout_info, nullptr, &layout_), "vkCreatePipelineLayout (", name_, ")");

        VkShaderModuleCreateInfo module_info{};

        module_info.sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO;
        module_info.codeSize = spirv.size_bytes();
        module_info.pCode = spirv.data();
        check(vkCreateShaderModule(device, &module_info, nullptr, &module), "vkCreateShaderModule (", name_, ")");
        // Specialization constant i (constant_id = i) is specialization[i], 4 bytes each.
        std::vector<VkSpecializationMapEntry> entries;
        for (uint32_t i = 0; i < specialization.size(); ++i)
            entries.push_back({i, i * uint32_t{sizeof(uint32_t)}, sizeof(uint32_t)});
        const VkSpecializationInfo specialization_info{static_cast<uint32_t>(entries.size()), entries.data(),
                                                       specialization.size_bytes(), specialization.data()};
        VkComputePipelineCreateInfo pipeline_info{};
        pipeline_info.sType = VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO;
        pipeline_info.stage = {VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO, nullptr, 0, VK_SHADER_STAGE_COMPUTE_BIT,
                               module, "main", specialization.empty() ? nullptr : &specialization_info};
        pipeline_info.layout = layout_;
        check(vkCreateComputePipelines(device, VK_NULL_HANDLE, 1, &pipeline_info, nullptr, &pipeline_),
              "vkCreateComputePipelines (", name_, ")");
        vkDestroyShaderModule(device, module, nullptr);  // the pipeline keeps what it needs
        module = VK_NULL_HANDLE;

        if (binding_count > 0) {
            std::vector<VkDescriptorPoolSize> pool_sizes;
            if (storage_count > 0) pool_sizes.push_back({VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, storage_count});
            if (texel_count > 0) pool_sizes.push_back({VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER, texel_count});
            VkDescriptorPoolCreateInfo pool_info{};
            pool_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
            pool_info.maxSets = 1;
            pool_info.poolSizeCount = static_cast<uint32_t>(pool_sizes.size());
            pool_info.pPoolSizes = pool_sizes.data();
            check(vkCreateDescriptorPool(device, &pool_info, nullptr, &pool_), "vkCreateDescriptorPool (", name_, ")");
            VkDescriptorSetAllocateInfo set_alloc{};
            set_alloc.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
            set_alloc.descriptorPool = pool_;
            set_alloc.descriptorSetCount = 1;
            set_alloc.pSetLayouts = &set_layout_;
            check(vkAllocateDescriptorSets(device, &set_alloc, &set_), "vkAllocateDescriptorSets (", name_, ")");
        }
    } catch (...) {
        if (module) vkDestroyShaderModule(device, module, nullptr);
        release();
        throw;
    }
}

void ComputePipeline::release_views() noexcept {
    if (state_ && !state_->abandoned)
        for (VkBufferView view : views_) vkDestroyBufferView(state_->device, view, nullptr);
    views_.clear();
}

void ComputePipeline::release() noexcept {
    if (!state_) return;
    release_views();
    if (!state_->abandoned) {
        const VkDevice device = state_->device;
        if (pool_) vkDestroyDescriptorPool(device, pool_, nullptr);  // frees the set
        if (pipeline_) vkDestroyPipeline(device, pipeline_, nullptr);
        if (layout_) vkDestroyPipelineLayout(device, layout_, nullptr);
        if (set_layout_) vkDestroyDescriptorSetLayout(device, set_layout_, nullptr);
    }
    pool_ = VK_NULL_HANDLE;
    set_ = VK_NULL_HANDLE;
    pipeline_ = VK_NULL_HANDLE;
    layout_ = VK_NULL_HANDLE;
    set_layout_ = VK_NULL_HANDLE;
}

ComputePipeline::~ComputePipeline() { release(); }

ComputePipeline::ComputePipeline(ComputePipeline&& other) noexcept
    : state_(std::exchange(other.state_, nullptr)),
      name_(std::move(other.name_)),
      bindings_(std::move(other.bindings_)),
      views_(std::exchange(other.views_, {})),
      push_constant_bytes_(other.push_constant_bytes_),
      bound_(std::exchange(other.bound_, false)),
      set_layout_(std::exchange(other.set_layout_, VK_NULL_HANDLE)),
      layout_(std::exchange(other.layout_, VK_NULL_HANDLE)),
      pipeline_(std::exchange(other.pipeline_, VK_NULL_HANDLE)),
      pool_(std::exchange(other.pool_, VK_NULL_HANDLE)),
      set_(std::exchange(other.set_, VK_NULL_HANDLE)) {}

ComputePipeline& ComputePipeline::operator=(ComputePipeline&& other) noexcept {
    if (this != &other) {
        release();
        state_ = std::exchange(other.state_, nullptr);
        name_ = std::move(other.name_);
        bindings_ = std::move(other.bindings_);
        views_ = std::exchange(other.views_, {});
        push_constant_bytes_ = other.push_constant_bytes_;
        bound_ = std::exchange(other.bound_, false);
        set_layout_ = std::exchange(other.set_layout_, VK_NULL_HANDLE);
        layout_ = std::exchange(other.layout_, VK_NULL_HANDLE);
        pipeline_ = std::exchange(other.pipeline_, VK_NULL_HANDLE);
        pool_ = std::exchange(other.pool_, VK_NULL_HANDLE);
        set_ = std::exchange(other.set_, VK_NULL_HANDLE);
    }
    return *this;
}

void ComputePipeline::bind(std::initializer_list<std::reference_wrapper<const Buffer>> buffers) {
    require(pipeline_ != VK_NULL_HANDLE, "bind on a moved-from compute pipeline");
    require(buffers.size() == bindings_.size(), "compute pipeline '", name_, "' has ", bindings_.size(),
            " buffer bindings; ", buffers.size(), " buffers were given");
    const VkPhysicalDeviceLimits& limits = state_->properties.limits;
    const uint32_t binding_count = static_cast<uint32_t>(bindings_.size());
    std::vector<VkDescriptorBufferInfo> infos(binding_count);
    std::vector<VkBufferView> views(binding_count, VK_NULL_HANDLE);
    std::vector<VkWriteDescriptorSet> writes;
    const auto destroy_new_views = [&] {
        for (VkBufferView view : views)
            if (view) vkDestroyBufferView(state_->device, view, nullptr);
    };
    try {
        uint32_t i = 0;
        for (const Buffer& buffer : buffers) {
            const Binding& binding = bindings_[i];
            require(buffer.handle() != VK_NULL_HANDLE, "compute pipeline '", name_, "': a moved-from buffer was given");
            VkWriteDescriptorSet write{};
            write.sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
            write.dstSet = set_;
            write.dstBinding = i;
            write.descriptorCount = 1;
            write.descriptorType = binding.type;
            if (binding.type == VK_DESCRIPTOR_TYPE_STORAGE_BUFFER) {
                require(buffer.size() <= limits.maxStorageBufferRange, "compute pipeline '", name_, "': buffer '",
                        buffer.name(), "' (", format_bytes(buffer.size()),
                        ") is larger than the device's largest storage buffer range (",
                        format_bytes(limits.maxStorageBufferRange), ")");
                infos[i] = {buffer.handle(), 0, VK_WHOLE_SIZE};
                write.pBufferInfo = &infos[i];
            } else {
                const VkDeviceSize element = texel_bytes(binding.format), elements = buffer.size() / element;
                require(buffer.usage() & VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, "compute pipeline '", name_,
                        "': buffer '", buffer.name(), "' was not made for uniform texel buffer use (binding ", i, ")");
                require(elements >= 1 && elements <= limits.maxTexelBufferElements, "compute pipeline '", name_,
                        "': buffer '", buffer.name(), "' holds ", elements, " texels of ", element,
                        " bytes; the device's texel buffers hold 1 to ", limits.maxTexelBufferElements);
                VkBufferViewCreateInfo view_info{};
                view_info.sType = VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO;
                view_info.buffer = buffer.handle();
                view_info.format = binding.format;
                view_info.offset = 0;
                view_info.range = elements * element;
                check(vkCreateBufferView(state_->device, &view_info, nullptr, &views[i]), "vkCreateBufferView (", name_,
                      ", buffer '", buffer.name(), "')");
                write.pTexelBufferView = &views[i];
            }
            writes.push_back(write);
            ++i;
        }
    } catch (...) {
        destroy_new_views();
        throw;
    }
    vkUpdateDescriptorSets(state_->device, binding_count, writes.data(), 0, nullptr);
    release_views();  // nothing pending uses them (see the contract)
    for (VkBufferView view : views)
        if (view) views_.push_back(view);
    bound_ = true;
}

void ComputePipeline::dispatch(VkCommandBuffer cmd, GroupCount groups, std::span<const std::byte> push_constants) const {
    require(pipeline_ != VK_NULL_HANDLE, "dispatch on a moved-from compute pipeline");
    require(bound_ || bindings_.empty(), "compute pipeline '", name_, "': dispatch before its buffers were bound");
    require(push_constants.size() == push_constant_bytes_, "compute pipeline '", name_, "' takes ", push_constant_bytes_,
            " bytes of push constants; ", push_constants.size(), " were given");
    const auto& max = state_->properties.limits.maxComputeWorkGroupCount;
    require(groups.x >= 1 && groups.y >= 1 && groups.z >= 1 && groups.x <= max[0] && groups.y <= max[1] && groups.z <= max[2],
            "compute pipeline '", name_, "': dispatch of ", groups.x, " x ", groups.y, " x ", groups.z,
            " workgroups (each from 1 to the device's limit ", max[0], " x ", max[1], " x ", max[2], ")");
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
    if (set_) vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set_, 0, nullptr);
    if (push_constant_bytes_ > 0)
        vkCmdPushConstants(cmd, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, push_constant_bytes_, push_constants.data());
    vkCmdDispatch(cmd, groups.x, groups.y, groups.z);
}

// ---------------------------------------------------------------------------------------------------------------
// Command buffers

CommandBuffer::CommandBuffer(const Context& ctx) : CommandBuffer(*ctx.state_) {}

CommandBuffer::CommandBuffer(const detail::ContextState& state) : state_(&state) {
    state.require_usable();
    VkCommandBufferAllocateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO;
    info.commandPool = state.command_pool;
    info.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    info.commandBufferCount = 1;
    check(vkAllocateCommandBuffers(state.device, &info, &cmd_), "vkAllocateCommandBuffers");
    try {
        VkFenceCreateInfo fence_info{};
        fence_info.sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO;
        check(vkCreateFence(state.device, &fence_info, nullptr, &fence_), "vkCreateFence");
        VkCommandBufferBeginInfo begin{};
        begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
        begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        check(vkBeginCommandBuffer(cmd_, &begin), "vkBeginCommandBuffer");
    } catch (...) {
        if (fence_) vkDestroyFence(state.device, fence_, nullptr);
        vkFreeCommandBuffers(state.device, state.command_pool, 1, &cmd_);
        throw;
    }
}

CommandBuffer::~CommandBuffer() {
    if (pending_ || state_->abandoned) return;  // possibly still in use by the device: left, not freed under it
    vkDestroyFence(state_->device, fence_, nullptr);
    vkFreeCommandBuffers(state_->device, state_->command_pool, 1, &cmd_);
}

void CommandBuffer::submit_and_wait(std::string_view what) {
    state_->require_usable();
    const VkDevice device = state_->device;
    memory_barrier(cmd_, VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, VK_ACCESS_MEMORY_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                   VK_ACCESS_HOST_READ_BIT);
    check(vkEndCommandBuffer(cmd_), "vkEndCommandBuffer (", what, ")");
    check(vkResetFences(device, 1, &fence_), "vkResetFences (", what, ")");
    VkSubmitInfo submit{};
    submit.sType = VK_STRUCTURE_TYPE_SUBMIT_INFO;
    submit.commandBufferCount = 1;
    submit.pCommandBuffers = &cmd_;
    check(vkQueueSubmit(state_->queue, 1, &submit, fence_), "vkQueueSubmit (", what, ")");
    pending_ = true;
    const auto timeout = std::chrono::duration_cast<std::chrono::nanoseconds>(state_->fence_timeout);
    const VkResult result = vkWaitForFences(device, 1, &fence_, VK_TRUE, static_cast<uint64_t>(timeout.count()));
    if (result == VK_TIMEOUT) {
        state_->abandoned = true;
        fail(what, ": the device did not finish within ", static_cast<double>(state_->fence_timeout.count()) / 1000.0,
             " s (the fence timeout); this Vulkan context takes no more work");
    }
    check(result, "vkWaitForFences (", what, ")");
    pending_ = false;
    VkCommandBufferBeginInfo begin{};
    begin.sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO;
    begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
    check(vkBeginCommandBuffer(cmd_, &begin), "vkBeginCommandBuffer (", what, ")");  // resets it (pool flag)
}

// ---------------------------------------------------------------------------------------------------------------
// Timestamps

DeviceTimer::DeviceTimer(const Context& ctx) : state_(ctx.state_.get()) {
    state_->require_usable();
    if (state_->timestamp_valid_bits == 0) return;
    VkQueryPoolCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO;
    info.queryType = VK_QUERY_TYPE_TIMESTAMP;
    info.queryCount = 2;
    check(vkCreateQueryPool(state_->device, &info, nullptr, &pool_), "vkCreateQueryPool (timestamps)");
}

DeviceTimer::~DeviceTimer() {
    if (pool_ && !state_->abandoned) vkDestroyQueryPool(state_->device, pool_, nullptr);
}

void DeviceTimer::start(VkCommandBuffer cmd) {
    if (!pool_) return;
    vkCmdResetQueryPool(cmd, pool_, 0, 2);
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, pool_, 0);
    started_ = true;
    stopped_ = false;
}

void DeviceTimer::stop(VkCommandBuffer cmd) {
    if (!pool_) return;
    require(started_, "DeviceTimer::stop before start");
    vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, pool_, 1);
    stopped_ = true;
}

std::optional<double> DeviceTimer::milliseconds() const {
    if (!pool_) return std::nullopt;
    require(started_ && stopped_, "DeviceTimer::milliseconds: start and stop were not both recorded");
    uint64_t ticks[2] = {0, 0};
    // No WAIT_BIT: asked before the command buffer completed, this is VK_NOT_READY rather than a hang.
    check(vkGetQueryPoolResults(state_->device, pool_, 0, 2, sizeof ticks, ticks, sizeof ticks[0], VK_QUERY_RESULT_64_BIT),
          "vkGetQueryPoolResults (device timer; was its command buffer submitted and waited for?)");
    const uint32_t bits = state_->timestamp_valid_bits;
    const uint64_t mask = bits >= 64 ? ~uint64_t{0} : (uint64_t{1} << bits) - 1;
    const uint64_t elapsed = (ticks[1] - ticks[0]) & mask;  // wraps within the valid bits
    return static_cast<double>(elapsed) * static_cast<double>(state_->properties.limits.timestampPeriod) / 1e6;
}

}  // namespace btf::vk
