#include "data/pyramid.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "base/error.h"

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

double lanczos3(double x) {
    if (x == 0) return 1;
    if (std::abs(x) >= 3) return 0;
    const double px = std::numbers::pi * x;
    return 3 * std::sin(px) * std::sin(px / 3) / (px * px);
}

// The taps of one output coordinate: first source index and normalised weights (clamped indices
// are folded into the border texel's weight).
struct Taps {
    std::vector<uint32_t> first;     // per output index
    std::vector<uint32_t> count;     // per output index
    std::vector<float> weights;      // concatenated
    std::vector<std::size_t> offset; // per output index, into weights
};

Taps make_taps(uint32_t source, uint32_t target) {
    const double scale = double(source) / target;  // source texels per target texel
    const double support = 3.0 * std::max(scale, 1.0);
    Taps t;
    for (uint32_t o = 0; o < target; ++o) {
        const double centre = (o + 0.5) * scale;
        const int lo = int(std::floor(centre - support)), hi = int(std::ceil(centre + support));
        std::vector<double> w(source, 0.0);
        double sum = 0;
        for (int i = lo; i <= hi; ++i) {
            const double k = lanczos3((i + 0.5 - centre) / std::max(scale, 1.0));
            w[std::size_t(std::clamp(i, 0, int(source) - 1))] += k;
            sum += k;
        }
        uint32_t first = source, last = 0;
        for (uint32_t i = 0; i < source; ++i)
            if (w[i] != 0) first = std::min(first, i), last = std::max(last, i);
        t.first.push_back(first);
        t.count.push_back(last - first + 1);
        t.offset.push_back(t.weights.size());
        for (uint32_t i = first; i <= last; ++i) t.weights.push_back(float(w[i] / sum));
    }
    return t;
}

}  // namespace

// Hand-written rather than OpenImageIO's resize: OIIO 2.4 evaluates the Lanczos kernel in 2-D (144
// taps per texel when halving), 33 ms per 256x256 image, which made it 85% of ingest time. The
// kernel is separable, so two 1-D passes compute the same result (tests compare both with OIIO and
// with a direct 2-D evaluation) in a fraction of the time.
Image resample_lanczos3(const Image& source, uint32_t width, uint32_t height) {
    require(source.width > 0 && source.height > 0 && width > 0 && height > 0, "cannot resample ", source.width, "x",
            source.height, " to ", width, "x", height);
    const uint32_t nc = source.channels;
    const Taps tx = make_taps(source.width, width), ty = make_taps(source.height, height);
    // Horizontal pass: source.height rows of `width` texels.
    Image rows(width, source.height, nc);
    for (uint32_t y = 0; y < source.height; ++y)
        for (uint32_t x = 0; x < width; ++x) {
            const float* w = &tx.weights[tx.offset[x]];
            for (uint32_t c = 0; c < nc; ++c) {
                float sum = 0;
                for (uint32_t k = 0; k < tx.count[x]; ++k) sum += w[k] * source.at(tx.first[x] + k, y, c);
                rows.at(x, y, c) = sum;
            }
        }
    Image out(width, height, nc);
    for (uint32_t y = 0; y < height; ++y) {
        const float* w = &ty.weights[ty.offset[y]];
        for (uint32_t x = 0; x < width; ++x)
            for (uint32_t c = 0; c < nc; ++c) {
                float sum = 0;
                for (uint32_t k = 0; k < ty.count[y]; ++k) sum += w[k] * rows.at(x, ty.first[y] + k, c);
                out.at(x, y, c) = sum;
            }
    }
    return out;
}

std::vector<Image> build_pyramid(Image level0) {
    const auto sizes = pyramid_level_sizes(level0.width, level0.height);
    std::vector<Image> levels;
    levels.reserve(sizes.size());
    levels.push_back(std::move(level0));
    for (std::size_t l = 1; l < sizes.size(); ++l)
        levels.push_back(resample_lanczos3(levels.back(), sizes[l].width, sizes[l].height));
    return levels;
}

}  // namespace btf
