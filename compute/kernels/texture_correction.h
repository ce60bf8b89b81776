// The correction passes of the appearance-space synthesis (texture/texture_synthesis.h, Lefebvre &
// Hoppe 2006): the kernel shaders/texture_correction.comp and its CPU twin, which give the same
// coordinates bit for bit.
//
// One level's correction: the synthesized coordinates (a grid of exemplar texel coordinates, which
// wraps) are improved in `passes` passes of four interleaved sub-passes (texels of even or odd x and
// y); in a sub-pass every texel takes, of its candidates, the one whose exemplar neighbourhood best
// matches the synthesized one, reading the grid as the sub-pass found it (so the result does not
// depend on the order texels are visited in, on the CPU's threads or the GPU's invocations, even
// where an odd size makes the wrap put neighbours in the same sub-pass).
//
//   wanted[n]     the appearance vector of the exemplar texel its neighbour n names (the 8 neighbours
//                 in kCorrectionNeighbours' order)
//   distance(c)   sum over n of |appearance[c + spacing x offset_n] - wanted[n]|^2
//   candidates    its own coordinate first, then for each neighbour offset d (dy, then dx, from -1):
//                 the coordinate that neighbour implies for it (its coordinate - spacing x d, kept
//                 inside; for d = 0 its own again, not counted twice), then that coordinate's
//                 kCorrectionCoherence similar texels (each kept inside); a candidate replaces the
//                 best only when strictly nearer
//
// Exemplar addressing: wrapped where the exemplar is periodic, clamped where it is not; "kept inside"
// wraps a periodic exemplar's coordinate, and keeps a non-periodic one's neighbourhood at `spacing`
// inside it where it fits (the synthesis's own rule, keep_inside below).
//
// Appearance vectors are integers (quantize_appearance: at most kAppearanceLimit in magnitude), so
// that a distance is an exact 32-bit sum on both sides: in floating point the device's order of
// summation and its fused multiply-adds change the last bits, a near-tie then picks another
// candidate, and the map diverges from there.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "vk/vulkan.h"

namespace btf {

inline constexpr uint32_t kCorrectionDims = 8;       // appearance dimensions
inline constexpr uint32_t kCorrectionCoherence = 2;  // similar texels per exemplar texel
inline constexpr int32_t kAppearanceLimit = 2047;    // 64 squared differences of 2 x 2047 fit 32 bits
inline constexpr std::array<std::array<int, 2>, 8> kCorrectionNeighbours = {
    {{-1, -1}, {0, -1}, {1, -1}, {-1, 0}, {1, 0}, {-1, 1}, {0, 1}, {1, 1}}};

// Values scaled by kAppearanceLimit / their largest magnitude and rounded (all 0 for all-zero input).
std::vector<int32_t> quantize_appearance(std::span<const float> values);

// What one level's correction reads.
struct CorrectionLevel {
    uint32_t exemplar_width = 0, exemplar_height = 0;
    bool periodic = true;
    uint32_t spacing = 1;                 // the level's exemplar spacing h
    std::span<const int32_t> appearance;  // per exemplar texel kCorrectionDims values, |v| <= kAppearanceLimit
    std::span<const uint32_t> similar;    // per exemplar texel kCorrectionCoherence texel indices
};

// The synthesized coordinates of one level: (x, y) per texel, row-major, each inside the exemplar.
struct CoordinateGrid {
    uint32_t width = 0, height = 0;
    std::vector<int32_t> coords;
};

// Exemplar texel (x, y)'s index, row-major: wrapped where the exemplar is periodic, clamped where not.
std::size_t exemplar_texel_index(uint32_t width, uint32_t height, bool periodic, int64_t x, int64_t y);
// x modulo n, in [0, n).
inline int64_t wrapped(int64_t x, int64_t n) { return ((x % n) + n) % n; }

// A coordinate kept inside the exemplar for neighbourhoods at `spacing` (see above).
void keep_inside(const CorrectionLevel& level, int64_t& x, int64_t& y);

// The CPU twin: `passes` passes over `grid`, in place, on `threads` threads (0: one per core).
// Throws btf::Error when the level or the grid is inconsistent (sizes, coordinates outside the
// exemplar, appearance values over the limit, similar texels outside it).
void correct_on_cpu(const CorrectionLevel& level, CoordinateGrid& grid, uint32_t passes, unsigned threads = 0);

// The most texels of a sub-pass one submission corrects by default: a submission must end within the
// context's fence timeout (5 minutes), and a 4096x4096 level's sub-pass as one ran past it on lavapipe
// (2 threads, about 40 us per texel); 1 << 18 texels take about 10 s there, a few ms on a GPU.
inline constexpr uint32_t kCorrectionTexelsPerSubmission = 1u << 18;

// The kernel. Keeps a reference to `ctx`, which must outlive it. Each run uploads the level and the
// grid, runs every sub-pass of every pass in turn (a copy of the grid, which it reads, then its
// texels in submissions of at most `texels_per_submission`) and reads the grid back.
class TextureCorrectionKernel {
public:
    explicit TextureCorrectionKernel(const vk::Context& ctx);
    void run(const CorrectionLevel& level, CoordinateGrid& grid, uint32_t passes,
             uint32_t texels_per_submission = kCorrectionTexelsPerSubmission);

private:
    const vk::Context* ctx_;
    vk::ComputePipeline pipeline_;
};

}  // namespace btf
