#include "pyramid.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include "error.h"

namespace btf {

std::vector<LevelSize> pyramid_level_sizes(uint32_t width, uint32_t height) {
    require(width > 0 && height > 0, "pyramid of an empty image (", width, "x", height, ")");
    std::vector<LevelSize> sizes{{width, height}};
    while (sizes.back().width > 1 || sizes.back().height > 1) {
        const LevelSize& s = sizes.back();
        sizes.push_back({std::max(1u, s.width / 2), std::max(1u, s.height / 2)});
    }
    return sizes;
}

namespace {
Image resample(const Image& source, uint32_t width, uint32_t height, int threads) {
    require(source.width > 0 && source.height > 0 && width > 0 && height > 0, "cannot resample ", source.width, "x",
            source.height, " to ", width, "x", height);
    const int nc = static_cast<int>(source.channels);
    OIIO::ImageSpec src_spec(static_cast<int>(source.width), static_cast<int>(source.height), nc, OIIO::TypeDesc::FLOAT);
    // ImageBuf wraps the caller's memory without copying; resize only reads it.
    OIIO::ImageBuf src(src_spec, const_cast<float*>(source.pixels.data()));
    Image out(width, height, source.channels);
    OIIO::ImageSpec dst_spec(static_cast<int>(width), static_cast<int>(height), nc, OIIO::TypeDesc::FLOAT);
    OIIO::ImageBuf dst(dst_spec, out.pixels.data());
    if (!OIIO::ImageBufAlgo::resize(dst, src, "lanczos3", 0.0f, OIIO::ROI(), threads))
        fail("Lanczos-3 resize ", source.width, "x", source.height, " -> ", width, "x", height, " failed: ", dst.geterror());
    return out;
}
}  // namespace

Image resample_lanczos3(const Image& source, uint32_t width, uint32_t height) { return resample(source, width, height, 0); }

std::vector<Image> build_pyramid(Image level0, int threads) {
    const auto sizes = pyramid_level_sizes(level0.width, level0.height);
    std::vector<Image> levels;
    levels.reserve(sizes.size());
    levels.push_back(std::move(level0));
    for (std::size_t l = 1; l < sizes.size(); ++l)
        levels.push_back(resample(levels.back(), sizes[l].width, sizes[l].height, threads));
    return levels;
}

}  // namespace btf
