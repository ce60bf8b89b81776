// The rendered error: how far what a renderer shows is from the measured data filtered the same way,
// between texel centres and between mip levels, for each of the viewer's filtering paths
// (model_filter.h). Texel-centre RMS cannot see what the viewer shows between texels: where
// neighbours describe the same appearance with different parameters, parameter filtering blends them
// into something else (DESIGN.md §2).
//
// Per model level, over 2x2 blocks of texels (block (x, y) spans the texels x..x+1, y..y+1, REPEAT
// addressing: the last row and column are the blocks across the material's edge, "wrap" blocks,
// where a tiled material meets itself):
//   centre          the model at the block's first texel's centre, clamped at 0 as rendered, against
//                   that texel's data: the texel-centre error on the same direction pairs.
//   between texels  at the four points (x + 1/2 + o, y + 1/2 + o'), o, o' in {1/4, 3/4} (texel units,
//                   centres at i + 1/2): a uniform grid over the block, what a 2x magnified render
//                   samples. Against the data bilinearly filtered with the sampler's weights.
//   between levels  the same points at LOD level + 1/2 (trilinear: half this level, half the next
//                   coarser one), against the two levels' data filtered likewise. Absent at the
//                   model's coarsest level.
//   seam            per filter: the wrap blocks' error over the interior's, each relative to the
//                   error of the block's own four texels at their centres (FilteredError::seam).
// Errors are RMS over points, direction pairs and channels; per block too (median and largest).
//
// Cost: evaluated on the CPU in double (PlaneModel), on `pairs` direction pairs drawn at random
// (fixed seed) from the store's, and at most `max_blocks` blocks per level (every wrap block, then
// interior blocks at random), so that a level costs a second or two whatever its size.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/level_store.h"
#include "model/model_file.h"
#include "model/model_filter.h"

namespace btf {

struct RenderedErrorOptions {
    std::size_t pairs = 256;
    std::size_t max_blocks = 1024;
    std::size_t levels = 0;  // only the model's finest `levels` levels (0: all)
    uint64_t seed = 0x72656e6465726564;
};

struct FilteredError {
    double rms = 0;           // every point, pair and channel
    double interior_rms = 0;  // the blocks inside the material
    double wrap_rms = 0;      // the blocks across its edge (0 where the level has none)
    double median_block = 0;  // the blocks' own RMS: median and largest
    double worst_block = 0;
    // How much worse the filtered model is across the edge than inside, for the texels it blends:
    // (wrap_rms / the wrap blocks' texels' own centre RMS) / (interior_rms / the interior blocks'
    // likewise). 1: no seam. The raw wrap_rms / interior_rms also counts where the material puts its
    // hard-to-fit texels (a weave's thread crossings may fall on the edge); 0 where there are no
    // wrap blocks.
    double seam = 0;
};

struct LevelRenderedError {
    std::size_t model_level = 0, store_level = 0;
    uint32_t width = 0, height = 0;
    std::size_t blocks = 0, wrap_blocks = 0, pairs = 0;
    double centre_rms = 0;
    std::array<FilteredError, 2> between_texels{};                 // by ModelFilter
    std::optional<std::array<FilteredError, 2>> between_levels;    // by ModelFilter
    // The texels filter's single frame with progressive sampling (one tap per pixel, chosen with
    // probability its weight; client/viewer/renderer.h): the expected error of one frame, sum over taps
    // of weight x (tap's model - filtered data)^2. The frames' average converges to the texels filter's
    // error above; this is what a view shows while it moves.
    FilteredError one_frame_between_texels;
    std::optional<FilteredError> one_frame_between_levels;
};

// Every level of `model` (or the finest options.levels) against `store`, finest first. Throws btf::Error when the model's levels
// do not lie in the store with the same sizes, or the store is not RGB.
std::vector<LevelRenderedError> rendered_error(const LevelStore& store, const ModelFile& model,
                                               const RenderedErrorOptions& options = {});

// The cheaper filter where it shows no more than texel filtering does: `parameters` (one evaluation per
// pixel from the sampler's blended planes: about twice the frame rate of the texels filter's exact
// sampling on lavapipe, and without its progressive sampling's noise in motion) when, at the
// model's finest level, its error between texels and between levels is within
// kParameterFilterTolerance of texel filtering's and its worst block within 3x of its median;
// `texels` otherwise (and for an empty list). Fits whose neighbours blend (a smoothness term, e.g.
// --c-smooth 1e-4) pass; fits without one rarely do (docs/MEASUREMENTS.md).
inline constexpr double kParameterFilterTolerance = 1.05;
ModelFilter recommended_filter(const std::vector<LevelRenderedError>& levels);

// As the report's JSON: per level {"level", "size", "blocks", "wrap_blocks", "pairs", "centre_rms",
// "between_texels": {"parameters": {...}, "texels": {...}, "texels_one_frame": {...}}, "between_levels": ... or
// null}.
nlohmann::json rendered_error_json(const std::vector<LevelRenderedError>& levels);

}  // namespace btf
