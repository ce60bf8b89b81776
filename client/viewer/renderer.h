// The viewer's renderer (thesis §3.3.6): an SRBF model on a mesh under a point light, evaluated per
// pixel by shaders/srbf_material.frag from the model's planes in a mipmapped texture array; and the
// texel-space mode that renders the flat sample as the dataset's camera saw it for one (light, view)
// pair. The window (window.h) and the headless renderer (offscreen.h) both draw through it, so a
// screenshot and a headless render of the same settings are the same image.
//
// Directions: the tangent frame of the model file (x along the image's rows, y up the image, z the
// normal). Orbit positions around the origin are given the same way, as (theta, phi) in degrees
// measured in the built-in plane's frame: world direction (sin t cos p, cos t, -sin t sin p), y up.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <glm/vec4.hpp>

#include "model/directions.h"
#include "gpu.h"
#include "mesh.h"
#include "model/model_file.h"
#include "model/model_filter.h"
#include "model/texture_layout.h"
#include "texture_map/texture_map.h"
#include "vk/vulkan.h"

namespace btf::viewer {

// Per-draw constants: the twin of shaders/viewer_frame.glsl.
struct FrameConstants {
    glm::mat4 view_proj{1.0f};
    glm::vec4 camera{0.0f};
    glm::vec4 light{0.0f};
    glm::vec4 settings{0.0f};  // exposure, tiling, texel-space LOD, unused
    glm::vec4 texel_view{1.0f, 1.0f, 0.0f, 0.0f};  // texel space: uv = texcoord * xy + zw
};
static_assert(sizeof(FrameConstants) == 128, "shaders/viewer_frame.glsl's layout");

struct Orbit {
    double theta_deg = 45;  // from the plane's normal (world +y), clamped to [0.5, 179.5] when used
    double phi_deg = 270;   // around it, from the plane's x axis towards its "up the image" (world -z)
    double distance = 3.2;
    bool operator==(const Orbit&) const = default;
};
// The world position of an orbit position, and the camera's up vector there (towards decreasing
// theta, defined everywhere, so a camera straight above the plane sees the image upright).
glm::dvec3 orbit_position(const Orbit& orbit);
glm::dvec3 orbit_up(const Orbit& orbit);

struct SceneSettings {
    Orbit camera{45, 270, 3.2};
    Orbit light{40, 315, 3.0};
    // The model's value times intensity / distance^2 reaches the eye: 9 makes the default light
    // distance give the model's own values.
    double light_intensity = 9;
    double exposure = 1;
    double tiling = 1;  // texture coordinates times this: the material repeats
    double fov_deg = 45;
    bool show_light = true;  // the light's small sphere
    bool operator==(const SceneSettings&) const = default;
};

// Texel space: the model's level `level` (0 = its finest), one (wi, wo) pair for all pixels (unit, in
// the tangent frame, z > 0). Through a texture map, the map's texels instead of the level's (each
// showing its exemplar texel's model at that LOD: the map's surface seen flat). By default every pixel is one texel at its centre; pixel (px, py) of the
// (magnification x the level's size) image samples the level's texel coordinates
// ((px + 0.5) / magnification + offset_x, (py + 0.5) / magnification + offset_y) (texel i centred at
// i + 0.5: an offset of 0.5 puts each pixel between four texels), at LOD level + between_levels
// (trilinear towards the next coarser level), so that a render can be compared with the data filtered
// the same way (model_filter.h) pixel for pixel.
struct TexelSpaceSettings {
    Vec3 wi{0, 0, 1}, wo{0, 0, 1};
    uint32_t level = 0;
    double exposure = 1;
    double offset_x = 0, offset_y = 0;  // texels
    uint32_t magnification = 1;
    double between_levels = 0;          // in [0, 1)
};

// The value the renderer shows for one texel in texel space, from the model's planes: PlaneModel
// (model_filter.h, tested equal to srbf_predict) of the texel, clamped at 0, times the exposure (the
// shader's CPU twin at a texel centre).
glm::dvec3 predict_texel(const ModelFile& model, uint32_t level, uint32_t x, uint32_t y, const Vec3& wi, const Vec3& wo,
                         double exposure = 1);

// How the planes are stored on the device: as the model file holds them (RGBA32F, RGBA16F for fp16
// models), or RGBA16F whatever the file holds (half the memory and bandwidth: ~18% faster on
// lavapipe, where the texture reads dominate; values within 1e-3 relative).
enum class TextureValues { as_model, fp16 };

// The model's planes on the device: one 2-D array texture, all the model's levels (finest first:
// LOD 0 is the model's level 0), with a trilinear, repeating sampler whose max LOD is the coarsest
// level the model has. With a texture map (texture_map.h) the surface is the map's: its texels show
// the exemplar texels it names (an R32G32_UINT texture the material reads by texelFetch; a 1x1
// stand-in without one, so that the material's binding is always valid). Throws btf::Error when the
// device cannot hold them (layers or size over its limits, no linear filtering of the format) and for
// a map of another size of model.
class ModelTextures {
public:
    ModelTextures(const vk::Context& ctx, const ModelFile& model, TextureValues values = TextureValues::as_model,
                  const TextureMap* map = nullptr);
    const TextureLayout& layout() const { return layout_; }
    VkImageView view() const { return image_->view(); }
    VkSampler sampler() const { return sampler_.get(); }
    uint32_t level_count() const { return uint32_t(level_sizes_.size()); }
    VkExtent2D level_size(uint32_t level) const { return level_sizes_.at(level); }
    // Whether the model's values are linear (srgb-decoded) rather than the data's stored values.
    bool linear_color() const { return linear_color_; }
    std::size_t device_bytes() const { return device_bytes_; }

    bool mapped() const { return mapped_; }
    VkImageView map_view() const { return map_image_->view(); }
    VkSampler map_sampler() const { return map_sampler_.get(); }
    // What a texel-space render covers, one pixel per texel: the level's texels, or the map's.
    VkExtent2D texel_space_size(uint32_t level) const { return mapped_ ? map_size_ : level_size(level); }

private:
    TextureLayout layout_;
    std::vector<VkExtent2D> level_sizes_;
    bool linear_color_ = false;
    std::size_t device_bytes_ = 0;
    std::optional<Image> image_;
    OwnedSampler sampler_;
    bool mapped_ = false;
    VkExtent2D map_size_{1, 1};
    std::optional<Image> map_image_;
    OwnedSampler map_sampler_;
};

// A mesh's vertices and indices on the device.
class GpuMesh {
public:
    GpuMesh(const vk::Context& ctx, const Mesh& mesh);
    void bind(VkCommandBuffer cmd) const;
    uint32_t index_count() const { return index_count_; }
    const std::string& name() const { return name_; }
    std::size_t triangle_count() const { return index_count_ / 3; }

private:
    std::string name_;
    vk::Buffer vertices_, indices_;
    uint32_t index_count_ = 0;
};

// The projection (Vulkan clip space, depth 0..1) times the view of an orbit camera at the aspect of `extent`.
glm::dmat4 view_projection(const SceneSettings& scene, VkExtent2D extent);
FrameConstants scene_constants(const SceneSettings& scene, VkExtent2D extent);
// `level_size`: the size of the settings' level.
FrameConstants texel_space_constants(const TexelSpaceSettings& settings, VkExtent2D level_size);

// How the texels filter reads its taps (model_filter.h):
//   exact        every tap, every frame: up to 8 evaluations of the model per pixel.
//   progressive  one tap per pixel and frame, chosen with probability its weight (stochastic texture
//                filtering: Pharr et al. 2024, "Filtering After Shading With Stochastic Texture
//                Filtering"), and the frames averaged while the view stays the same: one evaluation per
//                pixel and frame, and a still view converges to the exact image (the taps' proportions
//                within ~1/N of their weights after N frames, viewer_tap_numbers.glsl). A single
//                frame is noisy where neighbouring texels differ.
// The parameters filter has one tap: both are the same for it.
enum class TexelSampling { exact, progressive };
std::string_view texel_sampling_name(TexelSampling sampling);  // "exact", "progressive"
std::optional<TexelSampling> parse_texel_sampling(std::string_view name);
// A progressive renderer's frame: `index`, its place in the accumulation (0 starts it afresh, after any
// change of the view; n averages this frame with the n before it), and `sequence`, its place in the
// sequence of tap numbers (viewer_tap_numbers.glsl; taken modulo 2^24). A still image counts both from
// 0; a window keeps counting `sequence` across restarts, so that a moving view's noise changes from
// frame to frame instead of standing still on the screen. Other renderers ignore both.
struct ProgressiveFrame {
    uint32_t index = 0;
    uint32_t sequence = 0;
};

// The frames a progressive still image (a headless render, a screenshot of a still view) averages, and
// the most a window accumulates before it stops drawing a view that does not change.
inline constexpr uint32_t kProgressiveFrames = 64;

// The pipelines for one kind of target: colour `color_format` (left in `final_layout` after the
// pass) with a D32 depth buffer, filtering the model with `filter` (and, for the texels filter, reading
// its taps by `sampling`). On 8-bit targets a linear model is sRGB-encoded.
//
// Progressive (texels filter, progressive sampling): each frame is drawn into the renderer's own
// RGBA32F accumulation of the target's size (blended into the frames before it), then a resolve pass
// draws the average so far onto the target, encoded as a single frame would be. The accumulation is
// re-created when the extent changes: no frame recorded for another extent may still be in flight.
class Renderer {
public:
    static constexpr VkFormat kDepthFormat = VK_FORMAT_D32_SFLOAT;

    Renderer(const vk::Context& ctx, const ModelTextures& model, VkFormat color_format, VkImageLayout final_layout,
             ModelFilter filter = kDefaultViewerFilter, TexelSampling sampling = TexelSampling::exact);
    ModelFilter filter() const { return filter_; }
    bool progressive() const { return progressive_; }
    VkRenderPass render_pass() const { return render_pass_.get(); }
    VkFormat color_format() const { return color_format_; }

    // Records the render pass into `framebuffer` (colour + depth of `extent`): the mesh, and the
    // light's sphere where the scene shows it; `frame`: a progressive renderer's (above).
    void record_scene(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent, const GpuMesh& mesh,
                      const SceneSettings& scene, ProgressiveFrame frame = {}) const;
    // Progressive: records only the resolve pass, the accumulation of `extent` as it stands (a still view
    // whose average is done); it must have been drawn.
    void record_resolve(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent) const;
    // Records a texel-space pass; `extent` should be the level's size times the magnification.
    void record_texel_space(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent,
                            const TexelSpaceSettings& settings, ProgressiveFrame frame = {}) const;

private:
    struct Accumulation {
        VkExtent2D extent{};
        Image color, depth;
        OwnedFramebuffer framebuffer;
    };
    OwnedPipeline make_pipeline(std::string_view vertex, std::string_view fragment, bool mesh_input, bool texel_space) const;
    void begin(VkCommandBuffer cmd, VkRenderPass pass, VkFramebuffer framebuffer, VkExtent2D extent) const;
    // Where the frame's draws go: the target's pass, or (progressive) the accumulation's, its blend
    // weight set and, for frame 0, its colour cleared. finish() ends it (and resolves onto the target).
    void start(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent, ProgressiveFrame frame) const;
    void finish(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent) const;
    void resolve(VkCommandBuffer cmd, VkFramebuffer framebuffer, VkExtent2D extent) const;
    // The accumulation of `extent`, made (its layout transition recorded into `cmd`) when it has another.
    const Accumulation& accumulation(VkCommandBuffer cmd, VkExtent2D extent) const;

    const vk::Context* ctx_;
    const ModelTextures* model_;
    VkFormat color_format_;
    ModelFilter filter_;
    bool progressive_ = false;
    bool encode_srgb_ = false;
    OwnedRenderPass render_pass_;
    OwnedDescriptorSetLayout set_layout_;
    OwnedDescriptorPool pool_;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
    OwnedPipelineLayout pipeline_layout_;
    OwnedPipeline material_, texel_space_, light_;
    std::unique_ptr<GpuMesh> light_sphere_;
    // Progressive only: the accumulation's pass and the resolve pass's pipeline, its set (binding 0: the
    // accumulation) and sampler.
    OwnedRenderPass accumulate_pass_;
    OwnedDescriptorSetLayout resolve_set_layout_;
    OwnedDescriptorPool resolve_pool_;
    VkDescriptorSet resolve_set_ = VK_NULL_HANDLE;
    OwnedPipelineLayout resolve_layout_;
    OwnedPipeline resolve_;
    OwnedSampler resolve_sampler_;
    mutable std::optional<Accumulation> accumulation_;
};

// The name of the material shader variant for a shape (shaders/CMakeLists.txt names them so).
std::string material_variant(const ModelShape& shape);

}  // namespace btf::viewer
