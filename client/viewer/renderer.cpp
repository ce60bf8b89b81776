#include "renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>

#include <Imath/half.h>
#include <glm/gtc/matrix_transform.hpp>

#include <btf/viewer_shaders.h>

#include "base/error.h"
#include "model/srbf_model.h"

namespace btf::viewer {
namespace {

constexpr double kDegree = std::numbers::pi / 180;

double clamped_theta(const Orbit& o) { return std::clamp(o.theta_deg, 0.5, 179.5) * kDegree; }

std::span<const uint32_t> viewer_shader(std::string_view variant) {
    try {
        return viewer_shaders::find(variant);
    } catch (const std::out_of_range&) {
        fail("no viewer shader variant '", variant, "' is built in");
    }
}

// Copies `bytes` into `image` by `regions` and leaves it ready for the fragment shader.
void upload_image(const vk::Context& ctx, const Image& image, std::span<const std::byte> bytes,
                  const std::vector<VkBufferImageCopy>& regions, const std::string& name) {
    vk::Buffer source(ctx, bytes.size(), name + " (upload)");
    source.upload(bytes);
    const VkImage handle = image.handle();
    ctx.submit(
        [&](VkCommandBuffer cmd) {
            transition(cmd, handle, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                       VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, 0, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT);
            vkCmdCopyBufferToImage(cmd, source.handle(), handle, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, uint32_t(regions.size()),
                                   regions.data());
            transition(cmd, handle, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                       VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                       VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
        },
        name + " upload");
}

// A repeating sampler (the material's addressing is REPEAT everywhere).
OwnedSampler make_sampler(const vk::Context& ctx, VkFilter filter, VkSamplerMipmapMode mipmap, float max_lod, const char* name) {
    VkSamplerCreateInfo sampler{};
    sampler.sType = VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO;
    sampler.magFilter = filter;
    sampler.minFilter = filter;
    sampler.mipmapMode = mipmap;
    sampler.addressModeU = sampler.addressModeV = sampler.addressModeW = VK_SAMPLER_ADDRESS_MODE_REPEAT;
    sampler.minLod = 0;
    sampler.maxLod = max_lod;
    VkSampler handle = VK_NULL_HANDLE;
    vk::check(vkCreateSampler(ctx.device(), &sampler, nullptr, &handle), "vkCreateSampler (", name, ")");
    return OwnedSampler(ctx.device(), handle);
}

// A descriptor set of `bindings` combined image samplers (bindings 0..n-1, fragment stage), its layout and pool.
struct SamplerSet {
    OwnedDescriptorSetLayout layout;
    OwnedDescriptorPool pool;
    VkDescriptorSet set = VK_NULL_HANDLE;
};
SamplerSet make_sampler_set(VkDevice device, uint32_t bindings, const char* name) {
    std::vector<VkDescriptorSetLayoutBinding> entries(bindings);
    for (uint32_t b = 0; b < bindings; ++b)
        entries[b] = {b, VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, 1, VK_SHADER_STAGE_FRAGMENT_BIT, nullptr};
    VkDescriptorSetLayoutCreateInfo set_info{};
    set_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO;
    set_info.bindingCount = bindings;
    set_info.pBindings = entries.data();
    SamplerSet out;
    VkDescriptorSetLayout layout = VK_NULL_HANDLE;
    vk::check(vkCreateDescriptorSetLayout(device, &set_info, nullptr, &layout), "vkCreateDescriptorSetLayout (", name, ")");
    out.layout = OwnedDescriptorSetLayout(device, layout);
    const VkDescriptorPoolSize pool_size{VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER, bindings};
    VkDescriptorPoolCreateInfo pool_info{};
    pool_info.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO;
    pool_info.maxSets = 1;
    pool_info.poolSizeCount = 1;
    pool_info.pPoolSizes = &pool_size;
    VkDescriptorPool pool = VK_NULL_HANDLE;
    vk::check(vkCreateDescriptorPool(device, &pool_info, nullptr, &pool), "vkCreateDescriptorPool (", name, ")");
    out.pool = OwnedDescriptorPool(device, pool);
    VkDescriptorSetAllocateInfo alloc{};
    alloc.sType = VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO;
    alloc.descriptorPool = pool;
    alloc.descriptorSetCount = 1;
    alloc.pSetLayouts = &layout;
    vk::check(vkAllocateDescriptorSets(device, &alloc, &out.set), "vkAllocateDescriptorSets (", name, ")");
    return out;
}

// Points binding b of `set` at images[b] (read-only layouts).
void write_sampler_set(VkDevice device, VkDescriptorSet set, std::span<const VkDescriptorImageInfo> images) {
    std::vector<VkWriteDescriptorSet> writes(images.size());
    for (uint32_t b = 0; b < writes.size(); ++b) {
        writes[b].sType = VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET;
        writes[b].dstSet = set;
        writes[b].dstBinding = b;
        writes[b].descriptorCount = 1;
        writes[b].descriptorType = VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER;
        writes[b].pImageInfo = &images[b];
    }
    vkUpdateDescriptorSets(device, uint32_t(writes.size()), writes.data(), 0, nullptr);
}

// One set, and the frame's push constants (viewer_frame.glsl) where `push_constants`.
OwnedPipelineLayout make_pipeline_layout(VkDevice device, VkDescriptorSetLayout set_layout, bool push_constants, const char* name) {
    const VkPushConstantRange push{VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0, sizeof(FrameConstants)};
    VkPipelineLayoutCreateInfo layout_info{};
    layout_info.sType = VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO;
    layout_info.setLayoutCount = 1;
    layout_info.pSetLayouts = &set_layout;
    layout_info.pushConstantRangeCount = push_constants ? 1 : 0;
    layout_info.pPushConstantRanges = &push;
    VkPipelineLayout pipeline_layout = VK_NULL_HANDLE;
    vk::check(vkCreatePipelineLayout(device, &layout_info, nullptr, &pipeline_layout), "vkCreatePipelineLayout (", name, ")");
    return OwnedPipelineLayout(device, pipeline_layout);
}

// A graphics pipeline of the viewer: `constants` the fragment shader's specialisation constants 0..n-1
// (4 bytes each); mesh input (the vertex buffer, back faces culled, depth tested) or none (a full-target
// triangle); `accumulate`: blended as src x (constant alpha) + dst x (1 - constant alpha), the constant
// set per frame (dynamic), so that frame n of an accumulation weighs 1 / (n + 1).
struct PipelineSpec {
    std::string_view vertex, fragment;
    std::span<const uint32_t> constants;
    bool mesh_input = false;
    bool accumulate = false;
    VkPipelineLayout layout = VK_NULL_HANDLE;
    VkRenderPass render_pass = VK_NULL_HANDLE;
};

OwnedPipeline make_graphics_pipeline(VkDevice device, const PipelineSpec& spec) {
    const OwnedShaderModule vs = make_shader_module(device, viewer_shader(spec.vertex), std::string(spec.vertex));
    const OwnedShaderModule fs = make_shader_module(device, viewer_shader(spec.fragment), std::string(spec.fragment));
    std::vector<VkSpecializationMapEntry> entries(spec.constants.size());
    for (uint32_t i = 0; i < entries.size(); ++i) entries[i] = {i, 4 * i, 4};
    const VkSpecializationInfo specialization{uint32_t(entries.size()), entries.data(), spec.constants.size_bytes(),
                                              spec.constants.data()};
    VkPipelineShaderStageCreateInfo stages[2]{};
    stages[0].sType = stages[1].sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
    stages[0].stage = VK_SHADER_STAGE_VERTEX_BIT;
    stages[0].module = vs.get();
    stages[0].pName = "main";
    stages[1].stage = VK_SHADER_STAGE_FRAGMENT_BIT;
    stages[1].module = fs.get();
    stages[1].pName = "main";
    stages[1].pSpecializationInfo = &specialization;

    const VkVertexInputBindingDescription binding{0, sizeof(Vertex), VK_VERTEX_INPUT_RATE_VERTEX};
    const std::array<VkVertexInputAttributeDescription, 4> attributes{{
        {0, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(Vertex, position)},
        {1, 0, VK_FORMAT_R32G32B32_SFLOAT, offsetof(Vertex, normal)},
        {2, 0, VK_FORMAT_R32G32B32A32_SFLOAT, offsetof(Vertex, tangent)},
        {3, 0, VK_FORMAT_R32G32_SFLOAT, offsetof(Vertex, uv)},
    }};
    VkPipelineVertexInputStateCreateInfo input{};
    input.sType = VK_STRUCTURE_TYPE_PIPELINE_VERTEX_INPUT_STATE_CREATE_INFO;
    if (spec.mesh_input) {
        input.vertexBindingDescriptionCount = 1;
        input.pVertexBindingDescriptions = &binding;
        input.vertexAttributeDescriptionCount = uint32_t(attributes.size());
        input.pVertexAttributeDescriptions = attributes.data();
    }
    VkPipelineInputAssemblyStateCreateInfo assembly{};
    assembly.sType = VK_STRUCTURE_TYPE_PIPELINE_INPUT_ASSEMBLY_STATE_CREATE_INFO;
    assembly.topology = VK_PRIMITIVE_TOPOLOGY_TRIANGLE_LIST;
    VkPipelineViewportStateCreateInfo viewport{};
    viewport.sType = VK_STRUCTURE_TYPE_PIPELINE_VIEWPORT_STATE_CREATE_INFO;
    viewport.viewportCount = 1;
    viewport.scissorCount = 1;
    VkPipelineRasterizationStateCreateInfo raster{};
    raster.sType = VK_STRUCTURE_TYPE_PIPELINE_RASTERIZATION_STATE_CREATE_INFO;
    raster.polygonMode = VK_POLYGON_MODE_FILL;
    // Back faces see the surface from below, which shades black: culling them saves their fragments.
    raster.cullMode = spec.mesh_input ? VK_CULL_MODE_BACK_BIT : VK_CULL_MODE_NONE;
    raster.frontFace = VK_FRONT_FACE_COUNTER_CLOCKWISE;  // counter-clockwise in world space, after the y flip
    raster.lineWidth = 1.0f;
    VkPipelineMultisampleStateCreateInfo multisample{};
    multisample.sType = VK_STRUCTURE_TYPE_PIPELINE_MULTISAMPLE_STATE_CREATE_INFO;
    multisample.rasterizationSamples = VK_SAMPLE_COUNT_1_BIT;
    VkPipelineDepthStencilStateCreateInfo depth{};
    depth.sType = VK_STRUCTURE_TYPE_PIPELINE_DEPTH_STENCIL_STATE_CREATE_INFO;
    depth.depthTestEnable = spec.mesh_input ? VK_TRUE : VK_FALSE;
    depth.depthWriteEnable = spec.mesh_input ? VK_TRUE : VK_FALSE;
    depth.depthCompareOp = VK_COMPARE_OP_LESS;
    VkPipelineColorBlendAttachmentState blend_attachment{};
    blend_attachment.colorWriteMask =
        VK_COLOR_COMPONENT_R_BIT | VK_COLOR_COMPONENT_G_BIT | VK_COLOR_COMPONENT_B_BIT | VK_COLOR_COMPONENT_A_BIT;
    if (spec.accumulate) {
        blend_attachment.blendEnable = VK_TRUE;
        blend_attachment.srcColorBlendFactor = blend_attachment.srcAlphaBlendFactor = VK_BLEND_FACTOR_CONSTANT_ALPHA;
        blend_attachment.dstColorBlendFactor = blend_attachment.dstAlphaBlendFactor = VK_BLEND_FACTOR_ONE_MINUS_CONSTANT_ALPHA;
        blend_attachment.colorBlendOp = blend_attachment.alphaBlendOp = VK_BLEND_OP_ADD;
    }
    VkPipelineColorBlendStateCreateInfo blend{};
    blend.sType = VK_STRUCTURE_TYPE_PIPELINE_COLOR_BLEND_STATE_CREATE_INFO;
    blend.attachmentCount = 1;
    blend.pAttachments = &blend_attachment;
    const VkDynamicState dynamic_states[] = {VK_DYNAMIC_STATE_VIEWPORT, VK_DYNAMIC_STATE_SCISSOR, VK_DYNAMIC_STATE_BLEND_CONSTANTS};
    VkPipelineDynamicStateCreateInfo dynamic{};
    dynamic.sType = VK_STRUCTURE_TYPE_PIPELINE_DYNAMIC_STATE_CREATE_INFO;
    dynamic.dynamicStateCount = spec.accumulate ? 3 : 2;
    dynamic.pDynamicStates = dynamic_states;

    VkGraphicsPipelineCreateInfo info{};
    info.sType = VK_STRUCTURE_TYPE_GRAPHICS_PIPELINE_CREATE_INFO;
    info.stageCount = 2;
    info.pStages = stages;
    info.pVertexInputState = &input;
    info.pInputAssemblyState = &assembly;
    info.pViewportState = &viewport;
    info.pRasterizationState = &raster;
    info.pMultisampleState = &multisample;
    info.pDepthStencilState = &depth;
    info.pColorBlendState = &blend;
    info.pDynamicState = &dynamic;
    info.layout = spec.layout;
    info.renderPass = spec.render_pass;
    VkPipeline pipeline = VK_NULL_HANDLE;
    vk::check(vkCreateGraphicsPipelines(device, VK_NULL_HANDLE, 1, &info, nullptr, &pipeline), "vkCreateGraphicsPipelines (",
              spec.vertex, " + ", spec.fragment, ")");
    return OwnedPipeline(device, pipeline);
}

constexpr VkFormat kAccumulationFormat = VK_FORMAT_R32G32B32A32_SFLOAT;
// The tap numbers' frame index travels as a float (FrameConstants::settings.w): exact below 2^24.
constexpr uint32_t kSequenceLength = 1u << 24;

}  // namespace

glm::dvec3 orbit_position(const Orbit& o) {
    const double t = clamped_theta(o), p = o.phi_deg * kDegree;
    return o.distance * glm::dvec3(std::sin(t) * std::cos(p), std::cos(t), -std::sin(t) * std::sin(p));
}

glm::dvec3 orbit_up(const Orbit& o) {
    const double t = clamped_theta(o), p = o.phi_deg * kDegree;
    return {-std::cos(t) * std::cos(p), std::sin(t), std::cos(t) * std::sin(p)};
}

glm::dvec3 predict_texel(const ModelFile& model, uint32_t level, uint32_t x, uint32_t y, const Vec3& wi, const Vec3& wo,
                         double exposure) {
    const glm::dvec3 rgb = PlaneModel(model.shape, texel_planes(model, level, x, y))(wi, wo);
    return glm::max(rgb, glm::dvec3(0.0)) * exposure;
}

// ---------------------------------------------------------------------------------------------------------------

ModelTextures::ModelTextures(const vk::Context& ctx, const ModelFile& model, TextureValues values, const TextureMap* map)
    : layout_(texture_layout(model)), linear_color_(model.color == "srgb-decoded") {
    const bool half = model.precision == Precision::fp16 || values == TextureValues::fp16;
    const VkFormat format = half ? VK_FORMAT_R16G16B16A16_SFLOAT : VK_FORMAT_R32G32B32A32_SFLOAT;
    require(format_supports(ctx.physical_device(), format,
                            VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT | VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT |
                                VK_FORMAT_FEATURE_TRANSFER_DST_BIT),
            "device ", ctx.device_info().name, " cannot filter ", half ? "RGBA16F" : "RGBA32F",
            " textures linearly, which the viewer needs for the model's planes");
    const std::size_t value_bytes = half ? 2 : 4;
    const uint32_t layers = uint32_t(layout_.planes.size());

    // Every level's layers, consecutively: the copy's source, in the texture's value type.
    std::size_t total = 0;
    for (const ModelLevel& l : model.levels) total += std::size_t{l.width} * l.height * 4 * layers * value_bytes;
    std::vector<std::byte> staging(total);
    std::vector<VkBufferImageCopy> regions;
    std::size_t offset = 0;
    for (uint32_t level = 0; level < model.levels.size(); ++level) {
        const ModelLevel& l = model.levels[level];
        level_sizes_.push_back({l.width, l.height});
        const std::size_t layer_values = std::size_t{l.width} * l.height * 4;
        VkBufferImageCopy region{};
        region.bufferOffset = offset;
        region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, level, 0, layers};
        region.imageExtent = {l.width, l.height, 1};
        regions.push_back(region);
        for (uint32_t plane : layout_.planes) {
            const float* src = l.planes.data() + plane * layer_values;
            if (half) {
                auto* dst = reinterpret_cast<uint16_t*>(staging.data() + offset);
                for (std::size_t i = 0; i < layer_values; ++i) dst[i] = Imath::half(src[i]).bits();  // exact for fp16 files
            } else {
                std::memcpy(staging.data() + offset, src, layer_values * sizeof(float));
            }
            offset += layer_values * value_bytes;
        }
    }
    device_bytes_ = total;

    ImageSpec spec;
    spec.extent = level_sizes_.front();
    spec.levels = uint32_t(level_sizes_.size());
    spec.layers = layers;
    spec.format = format;
    spec.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
    spec.view_type = VK_IMAGE_VIEW_TYPE_2D_ARRAY;
    image_.emplace(ctx, spec, "model planes");

    upload_image(ctx, *image_, staging, regions, "model planes");

    // The model may stop before 1x1: the max LOD is its coarsest level.
    sampler_ = make_sampler(ctx, VK_FILTER_LINEAR, VK_SAMPLER_MIPMAP_MODE_LINEAR, float(level_sizes_.size() - 1), "model planes");

    // The map's texels as they are (texelFetch: no filtering, integer format), or a 1x1 stand-in.
    static constexpr uint32_t kStandIn[2] = {0, 0};
    std::span<const uint32_t> coords = kStandIn;
    if (map != nullptr) {
        require(map->width > 0 && map->height > 0 && map->coords.size() == std::size_t{map->width} * map->height * 2,
                "an empty or inconsistent texture map");
        require(map->exemplar_width == level_sizes_.front().width && map->exemplar_height == level_sizes_.front().height,
                "a texture map of a ", map->exemplar_width, "x", map->exemplar_height, " model cannot map this ",
                level_sizes_.front().width, "x", level_sizes_.front().height, " one");
        mapped_ = true;
        map_size_ = {map->width, map->height};
        coords = map->coords;  // uploaded from where it is: a 16384^2 map is 2 GiB
    }
    require(format_supports(ctx.physical_device(), VK_FORMAT_R32G32_UINT,
                            VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT | VK_FORMAT_FEATURE_TRANSFER_DST_BIT),
            "device ", ctx.device_info().name, " cannot sample R32G32_UINT textures, which texture maps need");
    ImageSpec map_spec;
    map_spec.extent = map_size_;
    map_spec.format = VK_FORMAT_R32G32_UINT;
    map_spec.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
    map_image_.emplace(ctx, map_spec, "texture map");
    VkBufferImageCopy map_region{};
    map_region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    map_region.imageExtent = {map_size_.width, map_size_.height, 1};
    upload_image(ctx, *map_image_, std::as_bytes(std::span(coords)), {map_region}, "texture map");
    map_sampler_ = make_sampler(ctx, VK_FILTER_NEAREST, VK_SAMPLER_MIPMAP_MODE_NEAREST, 0.0f, "texture map");
}

// ---------------------------------------------------------------------------------------------------------------

GpuMesh::GpuMesh(const vk::Context& ctx, const Mesh& mesh)
    : name_(mesh.name),
      vertices_(ctx, std::max<std::size_t>(1, mesh.vertices.size()) * sizeof(Vertex), "mesh vertices (" + mesh.name + ")",
                VK_BUFFER_USAGE_VERTEX_BUFFER_BIT),
      indices_(ctx, std::max<std::size_t>(1, mesh.indices.size()) * sizeof(uint32_t), "mesh indices (" + mesh.name + ")",
               VK_BUFFER_USAGE_INDEX_BUFFER_BIT),
      index_count_(uint32_t(mesh.indices.size())) {
    require(!mesh.indices.empty(), "mesh ", mesh.name, " has no triangles");
    for (uint32_t i : mesh.indices) require(i < mesh.vertices.size(), "mesh ", mesh.name, ": index ", i, " has no vertex");
    vertices_.upload(mesh.vertices);
    indices_.upload(mesh.indices);
}

void GpuMesh::bind(VkCommandBuffer cmd) const {
    const VkBuffer buffer = vertices_.handle();
    const VkDeviceSize offset = 0;
    vkCmdBindVertexBuffers(cmd, 0, 1, &buffer, &offset);
    vkCmdBindIndexBuffer(cmd, indices_.handle(), 0, VK_INDEX_TYPE_UINT32);
}

// ---------------------------------------------------------------------------------------------------------------

glm::dmat4 view_projection(const SceneSettings& scene, VkExtent2D extent) {
    const glm::dvec3 eye = orbit_position(scene.camera);
    const glm::dmat4 view = glm::lookAtRH(eye, glm::dvec3(0.0), orbit_up(scene.camera));
    const double aspect = double(extent.width) / double(std::max(1u, extent.height));
    glm::dmat4 projection = glm::perspectiveRH_ZO(scene.fov_deg * kDegree, aspect, 0.02, 100.0);
    projection[1][1] *= -1;  // Vulkan's clip y points down the image
    return projection * view;
}

FrameConstants scene_constants(const SceneSettings& scene, VkExtent2D extent) {
    FrameConstants c;
    c.view_proj = glm::mat4(view_projection(scene, extent));
    c.camera = glm::vec4(glm::vec3(orbit_position(scene.camera)), 1.0f);
    c.light = glm::vec4(glm::vec3(orbit_position(scene.light)), float(scene.light_intensity));
    c.settings = glm::vec4(float(scene.exposure), float(scene.tiling), 0.0f, 0.0f);
    return c;
}

FrameConstants texel_space_constants(const TexelSpaceSettings& s, VkExtent2D level_size) {
    require(s.magnification >= 1, "texel space: the magnification must be at least 1");
    require(s.between_levels >= 0 && s.between_levels < 1, "texel space: between_levels must lie in [0, 1), got ",
            s.between_levels);
    require(std::isfinite(s.offset_x) && std::isfinite(s.offset_y), "texel space: the offset must be finite");
    FrameConstants c;
    c.camera = glm::vec4(glm::vec3(s.wo), 0.0f);
    c.light = glm::vec4(glm::vec3(s.wi), 1.0f);
    c.settings = glm::vec4(float(s.exposure), 1.0f, float(s.level + s.between_levels), 0.0f);
    // texcoord spans the target (magnification x the level): uv = texcoord + offset / size.
    c.texel_view = glm::vec4(1.0f, 1.0f, float(s.offset_x / level_size.width), float(s.offset_y / level_size.height));
    return c;
}

std::string material_variant(const ModelShape& shape) {
    return cat("srbf_material_k", shape.modes, "_", shape.reparam == Reparam::mirror ? "mirror" : "linear");
}

std::string_view texel_sampling_name(TexelSampling sampling) {
    return sampling == TexelSampling::progressive ? "progressive" : "exact";
}

std::optional<TexelSampling> parse_texel_sampling(std::string_view name) {
    for (TexelSampling s : {TexelSampling::exact, TexelSampling::progressive})
        if (name == texel_sampling_name(s)) return s;
    return std::nullopt;
}

Renderer::Renderer(const vk::Context& ctx, const ModelTextures& model, VkFormat color_format, VkImageLayout final_layout,
                   ModelFilter filter, TexelSampling sampling)
    : ctx_(&ctx),
      model_(&model),
      color_format_(color_format),
      filter_(filter),
      progressive_(filter == ModelFilter::texels && sampling == TexelSampling::progressive) {
    const VkDevice device = ctx.device();
    const bool eight_bit = color_format == VK_FORMAT_R8G8B8A8_UNORM || color_format == VK_FORMAT_B8G8R8A8_UNORM;
    encode_srgb_ = eight_bit && model.linear_color();
    render_pass_ = make_render_pass(device, color_format, kDepthFormat, final_layout);

    // Binding 0 the model's planes, 1 the texture map (shaders/srbf_material.frag).
    SamplerSet material_set = make_sampler_set(device, 2, "viewer");
    set_layout_ = std::move(material_set.layout);
    pool_ = std::move(material_set.pool);
    set_ = material_set.set;
    const std::array<VkDescriptorImageInfo, 2> images{{
        {model.sampler(), model.view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL},
        {model.map_sampler(), model.map_view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL},
    }};
    write_sampler_set(device, set_, images);
    pipeline_layout_ = make_pipeline_layout(device, set_layout_.get(), true, "viewer");

    if (progressive_) {
        require(format_supports(ctx.physical_device(), kAccumulationFormat,
                                VK_FORMAT_FEATURE_COLOR_ATTACHMENT_BLEND_BIT | VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT),
                "device ", ctx.device_info().name, " cannot blend into RGBA32F targets, which progressive sampling accumulates in");
        accumulate_pass_ = make_render_pass(device, kAccumulationFormat, kDepthFormat, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                                            ColorLoad::load);
        SamplerSet resolve_set = make_sampler_set(device, 1, "viewer resolve");
        resolve_set_layout_ = std::move(resolve_set.layout);
        resolve_pool_ = std::move(resolve_set.pool);
        resolve_set_ = resolve_set.set;
        resolve_layout_ = make_pipeline_layout(device, resolve_set_layout_.get(), false, "viewer resolve");
        resolve_sampler_ = make_sampler(ctx, VK_FILTER_NEAREST, VK_SAMPLER_MIPMAP_MODE_NEAREST, 0.0f, "accumulation");
        const uint32_t encode = encode_srgb_ ? 1u : 0u;
        PipelineSpec resolve;
        resolve.vertex = "viewer_texel_space_vert";
        resolve.fragment = "viewer_resolve_frag";
        resolve.constants = std::span(&encode, 1);
        resolve.layout = resolve_layout_.get();
        resolve.render_pass = render_pass_.get();
        resolve_ = make_graphics_pipeline(device, resolve);
    }

    const std::string material = material_variant(model.layout().shape);
    material_ = make_pipeline("viewer_mesh_vert", material, true, false);
    texel_space_ = make_pipeline("viewer_texel_space_vert", material, false, true);
    light_ = make_pipeline("viewer_mesh_vert", "viewer_light_frag", true, false);
    light_sphere_ = std::make_unique<GpuMesh>(ctx, make_sphere(16, 8));
}

OwnedPipeline Renderer::make_pipeline(std::string_view vertex, std::string_view fragment, bool mesh_input, bool texel_space) const {
    // Specialisation: LOBES (the live count: the loop bound), TEXEL_SPACE, ENCODE_SRGB, FILTER_TEXELS, MAPPED,
    // STOCHASTIC_TAPS, ENCODED_AFTER (viewer_light.frag). A progressive frame goes to the float accumulation:
    // the resolve pass encodes.
    const bool encode_here = encode_srgb_ && !progressive_, encode_after = encode_srgb_ && progressive_;
    const std::array<uint32_t, 7> constants{model_->layout().shape.lobes,
                                            texel_space ? 1u : 0u,
                                            encode_here ? 1u : 0u,
                                            filter_ == ModelFilter::texels ? 1u : 0u,
                                            model_->mapped() ? 1u : 0u,
                                            progressive_ ? 1u : 0u,
                                            encode_after ? 1u : 0u};
    PipelineSpec spec;
    spec.vertex = vertex;
    spec.fragment = fragment;
    spec.constants = constants;
    spec.mesh_input = mesh_input;
    spec.accumulate = progressive_;
    spec.layout = pipeline_layout_.get();
    spec.render_pass = progressive_ ? accumulate_pass_.get() : render_pass_.get();
    return make_graphics_pipeline(ctx_->device(), spec);
}

const Renderer::Accumulation& Renderer::accumulation(VkCommandBuffer cmd, VkExtent2D extent) const {
    if (accumulation_ && accumulation_->extent.width == extent.width && accumulation_->extent.height == extent.height)
        return *accumulation_;
    accumulation_.reset();
    ImageSpec color;
    color.extent = extent;
    color.format = kAccumulationFormat;
    color.usage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_SAMPLED_BIT;
    ImageSpec depth = color;
    depth.format = kDepthFormat;
    depth.usage = VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT;
    depth.aspect = VK_IMAGE_ASPECT_DEPTH_BIT;
    Accumulation a{extent, Image(*ctx_, color, "accumulation"), Image(*ctx_, depth, "accumulation depth"), {}};
    a.framebuffer = make_framebuffer(ctx_->device(), accumulate_pass_.get(), a.color.view(), a.depth.view(), extent);
    // In the layout the accumulation's pass expects from the frame before (recorded before this frame's pass).
    transition(cmd, a.color.handle(), VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
               VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, 0, VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT, 0);
    const VkDescriptorImageInfo image{resolve_sampler_.get(), a.color.view(), VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
    write_sampler_set(ctx_->device(), resolve_set_, std::span(&image, 1));
    return accumulation_.emplace(std::move(a));
}

void Renderer::begin(VkCommandBuffer cmd, VkRenderPass pass, VkFramebuffer framebuffer, VkExtent2D extent) const {
    VkClearValue clear[2]{};
    clear[0].color = {{0.0f, 0.0f, 0.0f, 1.0f}};
    clear[1].depthStencil = {1.0f, 0};
    VkRenderPassBeginInfo begin{};
    begin.sType = VK_STRUCTURE_TYPE_RENDER_PASS_BEGIN_INFO;
    begin.renderPass = pass;
    begin.framebuffer = framebuffer;
    begin.renderArea = {{0, 0}, extent};
    begin.clearValueCount = 2;
    begin.pClearValues = clear;
    vkCmdBeginRenderPass(cmd, &begin, VK_SUBPASS_CONTENTS_INLINE);
    const VkViewport viewport{0, 0, float(extent.width), float(extent.height), 0, 1};
    const VkRect2D scissor{{0, 0}, extent};
    vkCmdSetViewport(cmd, 0, 1, &viewport);
    vkCmdSetScissor(cmd, 0, 1, &scissor);
}

void Renderer::start(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent, ProgressiveFrame frame) const {
    if (!progressive_) {
        begin(cmd, render_pass_.get(), framebuffer, extent);
    } else {
        begin(cmd, accumulate_pass_.get(), accumulation(cmd, extent).framebuffer.get(), extent);
        const float weight = 1.0f / (float(frame.index) + 1.0f);
        const float constants[4] = {0, 0, 0, weight};
        vkCmdSetBlendConstants(cmd, constants);
        if (frame.index == 0) {  // what no draw covers must not keep an earlier view
            VkClearAttachment clear{};
            clear.aspectMask = VK_IMAGE_ASPECT_COLOR_BIT;
            clear.colorAttachment = 0;
            clear.clearValue.color = {{0.0f, 0.0f, 0.0f, 1.0f}};
            const VkClearRect rect{{{0, 0}, extent}, 0, 1};
            vkCmdClearAttachments(cmd, 1, &clear, 1, &rect);
        }
    }
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, pipeline_layout_.get(), 0, 1, &set_, 0, nullptr);
}

void Renderer::finish(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent) const {
    vkCmdEndRenderPass(cmd);
    if (progressive_) resolve(cmd, framebuffer, extent);
}

void Renderer::record_resolve(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent) const {
    require(progressive_ && accumulation_ && accumulation_->extent.width == extent.width &&
                accumulation_->extent.height == extent.height,
            "a resolve pass needs a progressive renderer's accumulation of ", extent.width, "x", extent.height);
    resolve(cmd, framebuffer, extent);
}

void Renderer::resolve(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent) const {
    begin(cmd, render_pass_.get(), framebuffer, extent);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, resolve_.get());
    vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, resolve_layout_.get(), 0, 1, &resolve_set_, 0, nullptr);
    vkCmdDraw(cmd, 3, 1, 0, 0);
    vkCmdEndRenderPass(cmd);
}

void Renderer::record_scene(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent, const GpuMesh& mesh,
                            const SceneSettings& scene, ProgressiveFrame frame) const {
    start(cmd, framebuffer, extent, frame);
    const VkShaderStageFlags stages = VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT;
    FrameConstants constants = scene_constants(scene, extent);
    constants.settings.w = float(frame.sequence % kSequenceLength);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, material_.get());
    vkCmdPushConstants(cmd, pipeline_layout_.get(), stages, 0, sizeof constants, &constants);
    mesh.bind(cmd);
    vkCmdDrawIndexed(cmd, mesh.index_count(), 1, 0, 0, 0);
    if (scene.show_light) {
        const glm::dmat4 model = glm::scale(glm::translate(glm::dmat4(1.0), orbit_position(scene.light)), glm::dvec3(0.04));
        constants.view_proj = glm::mat4(view_projection(scene, extent) * model);
        vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, light_.get());
        vkCmdPushConstants(cmd, pipeline_layout_.get(), stages, 0, sizeof constants, &constants);
        light_sphere_->bind(cmd);
        vkCmdDrawIndexed(cmd, light_sphere_->index_count(), 1, 0, 0, 0);
    }
    finish(cmd, framebuffer, extent);
}

void Renderer::record_texel_space(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent,
                                  const TexelSpaceSettings& settings, ProgressiveFrame frame) const {
    require(settings.level < model_->level_count(), "texel space: level ", settings.level, " is not in the model (it has ",
            model_->level_count(), ")");
    start(cmd, framebuffer, extent, frame);
    FrameConstants constants = texel_space_constants(settings, model_->texel_space_size(settings.level));
    constants.settings.w = float(frame.sequence % kSequenceLength);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_GRAPHICS, texel_space_.get());
    vkCmdPushConstants(cmd, pipeline_layout_.get(), VK_SHADER_STAGE_VERTEX_BIT | VK_SHADER_STAGE_FRAGMENT_BIT, 0,
                       sizeof constants, &constants);
    vkCmdDraw(cmd, 3, 1, 0, 0);
    finish(cmd, framebuffer, extent);
}

}  // namespace btf::viewer
