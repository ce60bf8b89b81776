#include "offscreen.h"

#include <algorithm>
#include <chrono>

#include <OpenImageIO/imageio.h>

#include "base/error.h"
#include "image/image.h"

namespace btf::viewer {
namespace {

VkFormat color_format(TargetPrecision precision) {
    return precision == TargetPrecision::float32 ? VK_FORMAT_R32G32B32A32_SFLOAT : VK_FORMAT_R8G8B8A8_UNORM;
}

std::size_t pixel_bytes(TargetPrecision precision) { return precision == TargetPrecision::float32 ? 16 : 4; }

}  // namespace

OffscreenRenderer::OffscreenRenderer(const vk::Context& ctx, const ModelTextures& model, TargetPrecision precision,
                                     ModelFilter filter, TexelSampling sampling, uint32_t frames)
    : ctx_(&ctx),
      model_(&model),
      precision_(precision),
      renderer_(ctx, model, color_format(precision), VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, filter, sampling) {
    require(frames >= 1, "a render needs at least one frame");
    if (renderer_.progressive()) frames_ = frames;
}

OffscreenRenderer::Target& OffscreenRenderer::target(uint32_t width, uint32_t height) {
    if (target_ && target_->extent.width == width && target_->extent.height == height) return *target_;
    target_.reset();
    ImageSpec color;
    color.extent = {width, height};
    color.format = color_format(precision_);
    color.usage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT;
    ImageSpec depth = color;
    depth.format = Renderer::kDepthFormat;
    depth.usage = VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT;
    depth.aspect = VK_IMAGE_ASPECT_DEPTH_BIT;
    Target t{{width, height},
             Image(*ctx_, color, "render target"),
             Image(*ctx_, depth, "depth buffer"),
             {},
             vk::Buffer(*ctx_, VkDeviceSize{width} * height * pixel_bytes(precision_), "render read-back")};
    t.framebuffer = make_framebuffer(ctx_->device(), renderer_.render_pass(), t.color.view(), t.depth.view(), t.extent);
    return target_.emplace(std::move(t));
}

RenderedImage OffscreenRenderer::read(const Target& t) const {
    RenderedImage image{t.extent.width, t.extent.height, {}};
    const std::size_t values = std::size_t{image.width} * image.height * 4;
    if (precision_ == TargetPrecision::float32) {
        image.rgba = t.readback.download_vector<float>(values);
    } else {
        const auto bytes = t.readback.download_vector<uint8_t>(values);
        image.rgba.resize(values);
        std::transform(bytes.begin(), bytes.end(), image.rgba.begin(), [](uint8_t b) { return float(b) / 255.0f; });
    }
    return image;
}

namespace {
void record_readback(VkCommandBuffer cmd, VkImage image, VkExtent2D extent, VkBuffer buffer) {
    VkBufferImageCopy region{};
    region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
    region.imageExtent = {extent.width, extent.height, 1};
    vkCmdCopyImageToBuffer(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, buffer, 1, &region);
}
}  // namespace

RenderedImage OffscreenRenderer::render_scene(const GpuMesh& mesh, const SceneSettings& scene, uint32_t width, uint32_t height) {
    Target& t = target(width, height);
    ctx_->submit(
        [&](VkCommandBuffer cmd) {
            for (uint32_t f = 0; f < frames_; ++f) renderer_.record_scene(cmd, t.framebuffer.get(), t.extent, mesh, scene, {f, f});
            record_readback(cmd, t.color.handle(), t.extent, t.readback.handle());
        },
        "render");
    return read(t);
}

RenderedImage OffscreenRenderer::render_texel_space(const TexelSpaceSettings& settings) {
    require(settings.level < model_->level_count(), "texel space: level ", settings.level, " is not in the model (it has ",
            model_->level_count(), ")");
    const VkExtent2D size = model_->texel_space_size(settings.level);
    require(settings.magnification >= 1 && settings.magnification <= 64, "texel space: the magnification must be 1..64, got ",
            settings.magnification);
    Target& t = target(size.width * settings.magnification, size.height * settings.magnification);
    ctx_->submit(
        [&](VkCommandBuffer cmd) {
            for (uint32_t f = 0; f < frames_; ++f) renderer_.record_texel_space(cmd, t.framebuffer.get(), t.extent, settings, {f, f});
            record_readback(cmd, t.color.handle(), t.extent, t.readback.handle());
        },
        "texel-space render");
    return read(t);
}

double OffscreenRenderer::time_scene(const GpuMesh& mesh, const SceneSettings& scene, uint32_t width, uint32_t height,
                                     uint32_t frames) {
    Target& t = target(width, height);
    const auto start = std::chrono::steady_clock::now();
    ctx_->submit(
        [&](VkCommandBuffer cmd) {
            for (uint32_t f = 0; f < frames; ++f) renderer_.record_scene(cmd, t.framebuffer.get(), t.extent, mesh, scene, {f, f});
        },
        "timed renders");
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / frames;
}

void write_image(const std::filesystem::path& file, const RenderedImage& image) {
    // The RGB of the render through the project's one image writer (image/image.h: beside the file,
    // then committed into place): EXR as floats, anything else as 8 bits, clamped to [0, 1].
    btf::Image rgb(image.width, image.height, 3);
    for (std::size_t i = 0; i < rgb.texel_count(); ++i)
        for (std::size_t c = 0; c < 3; ++c) rgb.pixels[i * 3 + c] = image.rgba[i * 4 + c];
    const bool exr = file.extension() == ".exr" || file.extension() == ".EXR";
    btf::write_image(file, rgb, exr ? btf::PixelFormat::float32 : btf::PixelFormat::uint8);
}

RenderedImage read_image(const std::filesystem::path& file) {
    auto in = OIIO::ImageInput::open(file.string());
    require(in != nullptr, "cannot read ", file.string(), ": ", OIIO::geterror());
    const OIIO::ImageSpec& spec = in->spec();
    RenderedImage image{uint32_t(spec.width), uint32_t(spec.height), {}};
    const std::size_t channels = std::size_t(spec.nchannels);
    std::vector<float> pixels(std::size_t{image.width} * image.height * channels);
    require(in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, pixels.data()), "cannot read ", file.string(),
            ": ", in->geterror());
    image.rgba.assign(std::size_t{image.width} * image.height * 4, 1.0f);
    for (std::size_t i = 0; i < std::size_t{image.width} * image.height; ++i)
        for (std::size_t c = 0; c < std::min<std::size_t>(channels, 4); ++c) image.rgba[i * 4 + c] = pixels[i * channels + c];
    return image;
}

}  // namespace btf::viewer
