// Headless rendering: the renderer (renderer.h) into an offscreen colour + depth target, read back
// to the host. What `btf-client render` writes, what the tests compare and the benchmark times.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <vector>

#include "renderer.h"

namespace btf::viewer {

// RGBA pixels, row-major, top row first, as floats (8-bit targets give k / 255).
struct RenderedImage {
    uint32_t width = 0, height = 0;
    std::vector<float> rgba;
};

// The target's precision: 8 bits per channel (what a window shows and a PNG holds) or float (the
// model's values, for EXR and for comparisons at float tolerance).
enum class TargetPrecision { unorm8, float32 };

class OffscreenRenderer {
public:
    // The context and the textures must outlive it. With progressive sampling of the texels filter
    // (renderer.h) an image is the average of `frames` frames of the accumulation; otherwise one frame.
    OffscreenRenderer(const vk::Context& ctx, const ModelTextures& model, TargetPrecision precision,
                      ModelFilter filter = kDefaultViewerFilter, TexelSampling sampling = TexelSampling::exact,
                      uint32_t frames = kProgressiveFrames);

    RenderedImage render_scene(const GpuMesh& mesh, const SceneSettings& scene, uint32_t width, uint32_t height);
    // Texel space: the image has the level's size times the settings' magnification.
    RenderedImage render_texel_space(const TexelSpaceSettings& settings);
    // Seconds per frame of `frames` renders of the scene recorded into one submission (no read-back):
    // the renderer's throughput, for the benchmark (progressive: frames 0.. of one accumulation, each
    // with its resolve pass, as a window draws them).
    double time_scene(const GpuMesh& mesh, const SceneSettings& scene, uint32_t width, uint32_t height, uint32_t frames);

    const Renderer& renderer() const { return renderer_; }

private:
    struct Target {
        VkExtent2D extent{};
        Image color, depth;
        OwnedFramebuffer framebuffer;
        vk::Buffer readback;
    };
    Target& target(uint32_t width, uint32_t height);
    RenderedImage read(const Target& target) const;

    const vk::Context* ctx_;
    const ModelTextures* model_;
    TargetPrecision precision_;
    Renderer renderer_;
    uint32_t frames_ = 1;  // per image
    std::optional<Target> target_;
};

// Writes an image with OpenImageIO: 8 bits per channel for PNG and other 8-bit formats (values
// clamped to [0, 1] and rounded), float for EXR; alpha is dropped. Throws btf::Error naming the file.
void write_image(const std::filesystem::path& file, const RenderedImage& image);
// Reads an image as RGBA floats (for tests: screenshots against headless renders).
RenderedImage read_image(const std::filesystem::path& file);

}  // namespace btf::viewer
