#include "kernels/texture_correction.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/error.h"
#include "base/parallel.h"

namespace btf {
namespace {

// The shader's workgroup size (shaders/texture_correction.comp).
constexpr uint32_t kWorkgroupSize = 64;

// The shader's push-constant block (Params), member for member.
struct CorrectionPush {
    int32_t grid_width, grid_height;
    int32_t exemplar_width, exemplar_height;
    int32_t periodic, spacing;
    int32_t offset_x, offset_y;      // the sub-pass: texels (offset_x + 2i, offset_y + 2j)
    uint32_t sub_width;              // the sub-pass's texels per row
    uint32_t first_item, end_item;   // the sub-pass's texels (row-major) this dispatch corrects
    uint32_t groups_per_row;
};
static_assert(sizeof(CorrectionPush) == 48);

void check(const CorrectionLevel& level, const CoordinateGrid& grid) {
    const std::size_t texels = std::size_t{level.exemplar_width} * level.exemplar_height;
    require(texels > 0, "texture correction: an empty exemplar");
    require(level.exemplar_width <= 65536 && level.exemplar_height <= 65536, "texture correction: exemplar ",
            level.exemplar_width, "x", level.exemplar_height, " is over 65536 texels per side");
    require(level.spacing >= 1, "texture correction: spacing 0");
    require(level.appearance.size() == texels * kCorrectionDims, "texture correction: ", level.appearance.size(),
            " appearance values for ", texels, " texels x ", kCorrectionDims);
    require(level.similar.size() == texels * kCorrectionCoherence, "texture correction: ", level.similar.size(),
            " similar texels for ", texels, " texels x ", kCorrectionCoherence);
    for (int32_t v : level.appearance)
        require(v >= -kAppearanceLimit && v <= kAppearanceLimit, "texture correction: appearance value ", v, " over the limit ",
                kAppearanceLimit);
    for (uint32_t s : level.similar) require(s < texels, "texture correction: similar texel ", s, " outside the exemplar");
    require(grid.width > 0 && grid.height > 0 && grid.coords.size() == std::size_t{grid.width} * grid.height * 2,
            "texture correction: a ", grid.width, "x", grid.height, " grid of ", grid.coords.size() / 2, " coordinates");
    for (std::size_t i = 0; i < grid.coords.size(); i += 2)
        require(grid.coords[i] >= 0 && uint32_t(grid.coords[i]) < level.exemplar_width && grid.coords[i + 1] >= 0 &&
                    uint32_t(grid.coords[i + 1]) < level.exemplar_height,
                "texture correction: coordinate (", grid.coords[i], ", ", grid.coords[i + 1], ") of texel ", i / 2,
                " outside the exemplar");
}

std::size_t texel_index(const CorrectionLevel& level, int64_t x, int64_t y) {
    return exemplar_texel_index(level.exemplar_width, level.exemplar_height, level.periodic, x, y);
}

}  // namespace

std::size_t exemplar_texel_index(uint32_t width, uint32_t height, bool periodic, int64_t x, int64_t y) {
    const int64_t w = width, h = height;
    if (periodic) {
        x = wrapped(x, w), y = wrapped(y, h);
    } else {
        x = std::clamp<int64_t>(x, 0, w - 1);
        y = std::clamp<int64_t>(y, 0, h - 1);
    }
    return static_cast<std::size_t>(y * w + x);
}

std::vector<int32_t> quantize_appearance(std::span<const float> values) {
    double largest = 0;
    for (float v : values) {
        require(std::isfinite(v), "texture correction: a non-finite appearance value");
        largest = std::max(largest, std::abs(double(v)));
    }
    std::vector<int32_t> out(values.size(), 0);
    if (largest == 0) return out;
    const double scale = kAppearanceLimit / largest;
    for (std::size_t i = 0; i < values.size(); ++i)
        out[i] = std::clamp(static_cast<int32_t>(std::lround(double(values[i]) * scale)), -kAppearanceLimit, kAppearanceLimit);
    return out;
}

void keep_inside(const CorrectionLevel& level, int64_t& x, int64_t& y) {
    const int64_t w = level.exemplar_width, h = level.exemplar_height;
    if (level.periodic) {
        x = wrapped(x, w), y = wrapped(y, h);
    } else {  // every neighbourhood at the spacing inside the exemplar, where it fits
        const int64_t mx = std::min<int64_t>(level.spacing, (w - 1) / 2), my = std::min<int64_t>(level.spacing, (h - 1) / 2);
        x = std::clamp<int64_t>(x, mx, w - 1 - mx);
        y = std::clamp<int64_t>(y, my, h - 1 - my);
    }
}

void correct_on_cpu(const CorrectionLevel& level, CoordinateGrid& grid, uint32_t passes, unsigned threads) {
    check(level, grid);
    const int64_t cw = grid.width, ch = grid.height, spacing = level.spacing;
    std::vector<int32_t>& s = grid.coords;
    const int32_t* appearance = level.appearance.data();
    auto distance = [&](int64_t cx, int64_t cy, const std::array<const int32_t*, 8>& wanted) {
        uint32_t sum = 0;
        for (std::size_t n = 0; n < 8; ++n) {
            const int32_t* a = appearance + texel_index(level, cx + spacing * kCorrectionNeighbours[n][0],
                                                        cy + spacing * kCorrectionNeighbours[n][1]) * kCorrectionDims;
            for (uint32_t d = 0; d < kCorrectionDims; ++d) {
                const int32_t diff = a[d] - wanted[n][d];
                sum += uint32_t(diff * diff);
            }
        }
        return sum;
    };
    std::vector<int32_t> before;  // the grid as the sub-pass found it: what it reads
    for (uint32_t pass = 0; pass < passes; ++pass)
        for (int sub = 0; sub < 4; ++sub) {
            const int64_t ox = sub % 2, oy = sub / 2;
            before = s;
            parallel_for(0, std::size_t((ch - oy + 1) / 2), threads, [&](std::size_t row) {
                const int64_t y = oy + 2 * int64_t(row);
                for (int64_t x = ox; x < cw; x += 2) {
                    auto coord = [&](int64_t dx, int64_t dy) {
                        const std::size_t i = std::size_t(((y + dy + ch) % ch) * cw + (x + dx + cw) % cw) * 2;
                        return std::pair<int64_t, int64_t>{before[i], before[i + 1]};
                    };
                    std::array<const int32_t*, 8> wanted;
                    for (std::size_t n = 0; n < 8; ++n) {
                        const auto [nx, ny] = coord(kCorrectionNeighbours[n][0], kCorrectionNeighbours[n][1]);
                        wanted[n] = appearance + texel_index(level, nx, ny) * kCorrectionDims;
                    }
                    auto [bx, by] = coord(0, 0);
                    uint32_t best = distance(bx, by, wanted);
                    auto consider = [&](int64_t cx, int64_t cy) {
                        keep_inside(level, cx, cy);
                        const uint32_t d = distance(cx, cy, wanted);
                        if (d < best) best = d, bx = cx, by = cy;
                    };
                    for (int64_t dy = -1; dy <= 1; ++dy)
                        for (int64_t dx = -1; dx <= 1; ++dx) {
                            auto [nx, ny] = coord(dx, dy);
                            int64_t cx = nx - spacing * dx, cy = ny - spacing * dy;
                            keep_inside(level, cx, cy);
                            if (dx != 0 || dy != 0) consider(cx, cy);
                            for (uint32_t k = 0; k < kCorrectionCoherence; ++k) {
                                const uint32_t similar = level.similar[texel_index(level, cx, cy) * kCorrectionCoherence + k];
                                consider(int64_t(similar % level.exemplar_width), int64_t(similar / level.exemplar_width));
                            }
                        }
                    s[std::size_t(y * cw + x) * 2] = int32_t(bx);
                    s[std::size_t(y * cw + x) * 2 + 1] = int32_t(by);
                }
            });
        }
}

TextureCorrectionKernel::TextureCorrectionKernel(const vk::Context& ctx)
    : ctx_(&ctx), pipeline_(vk::ComputePipeline::embedded(ctx, "texture_correction", 4, sizeof(CorrectionPush))) {}

void TextureCorrectionKernel::run(const CorrectionLevel& level, CoordinateGrid& grid, uint32_t passes, uint32_t texels_per_submission) {
    check(level, grid);
    require(texels_per_submission > 0, "texture correction: no texels per submission");
    if (passes == 0) return;
    require(grid.coords.size() <= std::numeric_limits<uint32_t>::max(), "texture correction: ", grid.width, "x", grid.height,
            " texels are more than the kernel's 32-bit indices reach");
    vk::Buffer coords(*ctx_, grid.coords.size() * sizeof(int32_t), "texture correction coordinates");
    coords.upload(grid.coords);
    vk::Buffer before(*ctx_, coords.size(), "texture correction coordinates (as the sub-pass found them)");
    vk::Buffer appearance(*ctx_, level.appearance.size_bytes(), "texture correction appearance");
    appearance.upload(level.appearance);
    // The similar texels as (x, y): the device then divides nothing.
    std::vector<int32_t> similar_xy(level.similar.size() * 2);
    for (std::size_t i = 0; i < level.similar.size(); ++i) {
        similar_xy[2 * i] = int32_t(level.similar[i] % level.exemplar_width);
        similar_xy[2 * i + 1] = int32_t(level.similar[i] / level.exemplar_width);
    }
    vk::Buffer similar(*ctx_, similar_xy.size() * sizeof(int32_t), "texture correction similar texels");
    similar.upload(similar_xy);
    pipeline_.bind({before, coords, appearance, similar});

    for (uint32_t pass = 0; pass < passes; ++pass)
        for (int32_t sub = 0; sub < 4; ++sub) {
            const int32_t ox = sub % 2, oy = sub / 2;
            const uint32_t sub_width = (grid.width - uint32_t(ox) + 1) / 2, sub_height = (grid.height - uint32_t(oy) + 1) / 2;
            const uint32_t count = sub_width * sub_height;
            for (uint32_t first = 0; first < count; first += texels_per_submission) {  // none where a grid one texel wide has no odd column
                const uint32_t items = std::min(texels_per_submission, count - first);
                const vk::WorkgroupGrid groups = vk::workgroup_grid((uint64_t{items} + kWorkgroupSize - 1) / kWorkgroupSize, ctx_->limits());
                const CorrectionPush push{int32_t(grid.width), int32_t(grid.height), int32_t(level.exemplar_width),
                                          int32_t(level.exemplar_height), level.periodic ? 1 : 0, int32_t(level.spacing),
                                          ox, oy, sub_width, first, first + items, groups.items_per_row};
                vk::CommandBuffer cmd(*ctx_);
                // The previous submission's writes (the grid and its copy) before anything here reads them.
                vk::barrier(cmd.handle(), vk::Stage::compute, vk::Stage::transfer);
                vk::barrier(cmd.handle(), vk::Stage::transfer, vk::Stage::compute);
                if (first == 0) {  // the sub-pass reads the grid as it found it: a copy
                    const VkBufferCopy whole{0, 0, coords.size()};
                    vkCmdCopyBuffer(cmd.handle(), coords.handle(), before.handle(), 1, &whole);
                    vk::barrier(cmd.handle(), vk::Stage::transfer, vk::Stage::compute);
                }
                pipeline_.dispatch(cmd.handle(), groups.groups, push);
                cmd.submit_and_wait("texture correction");
            }
        }
    grid.coords = coords.download_vector<int32_t>(grid.coords.size());
}

}  // namespace btf
