// What a renderer shows between texel centres and between mip levels: the CPU twin of the viewer's
// two filtering paths (shaders/srbf_material.frag), which the rendered error (rendered_error.h) and
// the viewer's tests evaluate.
//
//   parameters  the sampler filters the model's planes (VK_FILTER_LINEAR, MIPMAP_MODE_LINEAR, REPEAT)
//               and the model is evaluated once from the blended planes (centres renormalised).
//               Cheap, but blended SRBF parameters of two texels in different basins describe
//               neither (DESIGN.md §2, thesis §3.3.4).
//   texels      the model is evaluated at each texel the sampler would read (texelFetch), each value
//               clamped at 0 as the renderer shows it, and the colours are blended with the
//               sampler's weights: exact colour-domain filtering (thesis §4.4).
//
// Coordinates are the sampler's: (u, v) in [0, 1) over the material (u along the image's rows, v
// down them, as the planes are stored), texel i of a level of width W centred at (i + 0.5) / W,
// REPEAT addressing (the material tiles: the last texel blends with the first), `lod` the mip level
// relative to the model's finest level (levels[0]), clamped to the model's levels.
// Everything here is double precision and needs neither Vulkan nor the fitter (btf_model_io).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "model/directions.h"
#include "model/model_file.h"

namespace btf {

enum class ModelFilter { parameters, texels };
inline constexpr ModelFilter kModelFilters[] = {ModelFilter::parameters, ModelFilter::texels};
std::string_view model_filter_name(ModelFilter filter);  // "parameters", "texels"
std::optional<ModelFilter> parse_model_filter(std::string_view name);

// The filter the fit recommends for this model, recorded in its settings (ModelFile::fit, key
// kViewerFilterKey) from the measured rendered error (rendered_error.h, recommended_filter); nullopt
// where the model records none (older files) or one this version does not know.
inline constexpr const char* kViewerFilterKey = "viewer_filter";
std::optional<ModelFilter> model_recommended_filter(const ModelFile& model);

// How renderers (the viewer, btf-export's shader) filter a model between texels and levels unless
// told otherwise, where the model recommends nothing.
inline constexpr ModelFilter kDefaultViewerFilter = ModelFilter::texels;
// A renderer's filter option (btf-client view/render, btf-export): "auto" (`asked` left nullopt, for
// chosen_model_filter to decide) or a filter's name; false for anything else, whose message is
// "must be " + model_filter_choices() + ", got ...".
bool parse_filter_choice(std::string_view name, std::optional<ModelFilter>& asked);
std::string model_filter_choices();  // "'auto', 'parameters' or 'texels'"
// The filter to use: the one asked for, else the model's recommended one, else the default.
inline ModelFilter chosen_model_filter(std::optional<ModelFilter> asked, const ModelFile& model) {
    return asked ? *asked : model_recommended_filter(model).value_or(kDefaultViewerFilter);
}

// One texel's model from its plane values (model_plane_count(shape) x 4, the model file's plane
// order: mode angles, then per lobe the amplitude and one (centre, bandwidth) per mode), decoded
// once so that it can be evaluated for many direction pairs. Centres are renormalised (blended
// planes shorten them), exactly as the viewer's shader does; the result is the model's value,
// unclamped (srbf_predict of the same texel's parameters, to float rounding of the planes).
class PlaneModel {
public:
    PlaneModel(const ModelShape& shape, std::span<const double> plane_values);
    Vec3 operator()(const Vec3& wi, const Vec3& wo) const;

private:
    ModelShape shape_;
    std::vector<double> alpha_;        // per mode
    std::vector<Vec3> amplitude_;      // per lobe
    std::vector<Vec3> centre_;         // per lobe and mode, unit
    std::vector<double> bandwidth_;    // per lobe and mode
};

// The plane values of texel (x, y) of model level `level` (model_plane_count x 4 doubles).
std::vector<double> texel_planes(const ModelFile& model, std::size_t level, uint32_t x, uint32_t y);

// One texel the sampler reads, and its weight.
struct SamplerTap {
    uint32_t level = 0;  // model level (0: levels[0])
    uint32_t x = 0, y = 0;
    double weight = 0;
};
// The sampler's taps at (u, v) and lod: bilinear within each level, linear between the two levels
// around lod; taps of zero weight left out, weights summing to 1. Throws btf::Error for a non-finite
// coordinate or a model without levels.
std::vector<SamplerTap> sampler_taps(const ModelFile& model, double u, double v, double lod);

// The texels path with one tap per pixel and frame (the viewer's progressive sampling,
// shaders/srbf_material_eval.glsl's one_texel): three numbers in [0, 1) choose one of sampler_taps'
// taps with probability its weight (the coarser level where numbers[2] < its weight, then in that level
// the second column where numbers[0] < its weight, the second row where numbers[1] < its weight).
// Averaged over frames whose numbers cover [0, 1)^3 evenly, the taps' models give the texels path's
// value. The tap's weight is 1.
using TapNumbers = std::array<double, 3>;
SamplerTap stochastic_tap(const ModelFile& model, double u, double v, double lod, const TapNumbers& numbers);
// The numbers the viewer uses for pixel (px, py) in frame `frame` of its sequence, bit for bit as
// shaders/viewer_tap_numbers.glsl: a per-pixel rotation (PCG3D) of the R3 low-discrepancy sequence.
TapNumbers progressive_tap_numbers(uint32_t px, uint32_t py, uint32_t frame);

// The value the renderer shows at (u, v, lod) for one direction pair with `filter`: the model clamped
// at 0 (the parameters path clamps after evaluating the blended planes, the texels path each tap
// before blending). Decodes every tap afresh: for many points, rendered_error.h caches texels.
Vec3 filtered_model_value(const ModelFile& model, ModelFilter filter, double u, double v, double lod, const Vec3& wi,
                          const Vec3& wo);

// The plane values the parameters path evaluates: the taps' planes blended with their weights.
std::vector<double> blended_planes(const ModelFile& model, std::span<const SamplerTap> taps);

}  // namespace btf
