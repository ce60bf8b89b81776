// The mipmap pyramid against a direct Lanczos-3 reference (thesis eq. 3.12, a = 3).
#include <cmath>
#include <numbers>
#include <random>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "data/pyramid.h"

namespace btf {
namespace {

// Written out again on purpose: a reference shares no code with what it checks.
double lanczos3(double x) {
    if (x == 0) return 1;
    if (std::abs(x) >= 3) return 0;
    const double px = std::numbers::pi * x;
    return 3 * std::sin(px) * std::sin(px / 3) / (px * px);
}

// Direct 2-D evaluation (not separable passes) of the resampling the pyramid promises: a Lanczos-3
// kernel spanning 3 destination texels each side, normalised weights, clamped borders.
Image reference_resample(const Image& src, uint32_t w, uint32_t h) {
    Image out(w, h, src.channels);
    const double sx = double(src.width) / w, sy = double(src.height) / h;
    for (uint32_t oy = 0; oy < h; ++oy)
        for (uint32_t ox = 0; ox < w; ++ox) {
            const double cx = (ox + 0.5) * sx, cy = (oy + 0.5) * sy;
            for (uint32_t c = 0; c < src.channels; ++c) {
                double sum = 0, weight = 0;
                for (int iy = int(std::floor(cy - 3 * sy)) - 1; iy <= int(std::ceil(cy + 3 * sy)) + 1; ++iy)
                    for (int ix = int(std::floor(cx - 3 * sx)) - 1; ix <= int(std::ceil(cx + 3 * sx)) + 1; ++ix) {
                        const double k = lanczos3((ix + 0.5 - cx) / sx) * lanczos3((iy + 0.5 - cy) / sy);
                        const auto x = uint32_t(std::clamp(ix, 0, int(src.width) - 1));
                        const auto y = uint32_t(std::clamp(iy, 0, int(src.height) - 1));
                        sum += k * src.at(x, y, c);
                        weight += k;
                    }
                out.at(ox, oy, c) = float(sum / weight);
            }
        }
    return out;
}

Image random_image(uint32_t w, uint32_t h, unsigned seed) {
    std::mt19937 rng(seed);
    Image image(w, h, 3);
    for (float& v : image.pixels) v = float(rng() % 10000) / 10000.0f;
    return image;
}

// OpenImageIO's resize with its "lanczos3" filter: the library implementation the pyramid reproduces.
Image oiio_resample(const Image& src, uint32_t w, uint32_t h) {
    OIIO::ImageBuf in(OIIO::ImageSpec(int(src.width), int(src.height), int(src.channels), OIIO::TypeDesc::FLOAT),
                      const_cast<float*>(src.pixels.data()));
    Image out(w, h, src.channels);
    OIIO::ImageBuf dst(OIIO::ImageSpec(int(w), int(h), int(src.channels), OIIO::TypeDesc::FLOAT), out.pixels.data());
    EXPECT_TRUE(OIIO::ImageBufAlgo::resize(dst, in, "lanczos3"));
    return out;
}

double max_difference(const Image& a, const Image& b) {
    EXPECT_EQ(a.pixels.size(), b.pixels.size());
    double worst = 0;
    for (std::size_t i = 0; i < a.pixels.size(); ++i) worst = std::max(worst, double(std::abs(a.pixels[i] - b.pixels[i])));
    return worst;
}

TEST(Pyramid, LevelSizesHalveDownToOne) {
    const auto s = pyramid_level_sizes(142, 37);
    const std::vector<std::pair<uint32_t, uint32_t>> expected = {{142, 37}, {71, 18}, {35, 9}, {17, 4},
                                                                 {8, 2},    {4, 1},   {2, 1},  {1, 1}};
    ASSERT_EQ(s.size(), expected.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
        EXPECT_EQ(s[i].width, expected[i].first) << i;
        EXPECT_EQ(s[i].height, expected[i].second) << i;
    }
    EXPECT_EQ(pyramid_level_sizes(1, 1).size(), 1u);
    EXPECT_EQ(pyramid_level_sizes(256, 256).size(), 9u);
    EXPECT_THROW(pyramid_level_sizes(0, 4), Error);
}

TEST(Pyramid, MatchesDirectLanczos3ReferenceAndOpenImageIO) {
    for (const auto& [w, h] : {std::pair{23u, 14u}, std::pair{64u, 64u}, std::pair{5u, 1u}}) {
        const Image base = random_image(w, h, 7);
        const auto levels = build_pyramid(base);
        ASSERT_EQ(levels.size(), pyramid_level_sizes(w, h).size());
        for (std::size_t l = 1; l < levels.size(); ++l) {
            const Image& parent = levels[l - 1];
            const std::string where = cat("level ", l, " of ", w, "x", h, " (", levels[l].width, "x", levels[l].height, ")");
            EXPECT_LT(max_difference(levels[l], reference_resample(parent, levels[l].width, levels[l].height)), 2e-5) << where;
            EXPECT_LT(max_difference(levels[l], oiio_resample(parent, levels[l].width, levels[l].height)), 2e-5) << where;
        }
    }
    // Ratios other than 2 (the resampler is general).
    const Image base = random_image(30, 20, 3);
    EXPECT_LT(max_difference(resample_lanczos3(base, 7, 9), reference_resample(base, 7, 9)), 2e-5);
    EXPECT_LT(max_difference(resample_lanczos3(base, 7, 9), oiio_resample(base, 7, 9)), 2e-5);
}

TEST(Pyramid, PreservesConstantsAndRingsAtEdges) {
    // A constant image stays constant (weights sum to one) ...
    Image flat(16, 16, 3, 0.25f);
    for (const Image& level : build_pyramid(flat))
        for (float v : level.pixels) EXPECT_NEAR(v, 0.25f, 1e-6f);
    // ... and a step edge overshoots: Lanczos-3 has negative lobes, which a box or tent filter has not.
    Image step(32, 1, 3);
    for (uint32_t x = 0; x < 32; ++x)
        for (uint32_t c = 0; c < 3; ++c) step.at(x, 0, c) = x < 16 ? 0.0f : 1.0f;
    const Image half = resample_lanczos3(step, 16, 1);
    float lowest = 1, highest = 0;
    for (float v : half.pixels) lowest = std::min(lowest, v), highest = std::max(highest, v);
    EXPECT_LT(lowest, -1e-3f);
    EXPECT_GT(highest, 1.0f + 1e-3f);
}

}  // namespace
}  // namespace btf
