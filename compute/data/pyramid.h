// The mipmap pyramid of one direction image (thesis §3.3.2).
//
// Level 0 is the image as measured; each coarser level halves both sizes (rounding down, at least 1)
// down to 1x1, and is resampled from the level below with the Lanczos-3 filter (thesis eq. 3.12,
// a = 3): a separable kernel, applied in two 1-D passes (pyramid.cpp says why not OpenImageIO's
// resize, which the tests compare it with), that spans 3 destination texels on each side, weights
// normalised to sum 1, image borders extended by clamping. Lanczos rings, so coarse
// levels may hold values slightly outside the range of the input; they are kept (the fit is a
// least-squares fit and clipping would bias it).
#pragma once

#include <cstdint>
#include <vector>

#include "image/image.h"

namespace btf {

struct LevelSize {
    uint32_t width = 0;
    uint32_t height = 0;
    std::size_t texel_count() const { return std::size_t{width} * height; }
};

// The sizes of every level, finest (level 0) first, down to 1x1.
std::vector<LevelSize> pyramid_level_sizes(uint32_t width, uint32_t height);

// Resamples an image to width x height with Lanczos-3 (any ratio).
Image resample_lanczos3(const Image& source, uint32_t width, uint32_t height);

// Every level of the image's pyramid; element 0 is the image itself. Single-threaded: callers run
// images in parallel.
std::vector<Image> build_pyramid(Image level0);

}  // namespace btf
