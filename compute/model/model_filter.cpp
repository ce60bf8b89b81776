#include "model/model_filter.h"

#include <algorithm>
#include <array>
#include <cmath>

#include <glm/common.hpp>

#include "base/error.h"
#include "model/srbf_model.h"

namespace btf {

std::string_view model_filter_name(ModelFilter filter) {
    return filter == ModelFilter::parameters ? "parameters" : "texels";
}

std::optional<ModelFilter> parse_model_filter(std::string_view name) {
    for (ModelFilter f : kModelFilters)
        if (model_filter_name(f) == name) return f;
    return std::nullopt;
}

bool parse_filter_choice(std::string_view name, std::optional<ModelFilter>& asked) {
    asked.reset();
    if (name == "auto") return true;
    asked = parse_model_filter(name);
    return asked.has_value();
}

std::string model_filter_choices() {
    std::string names = "'auto'";
    for (std::size_t i = 0; i < std::size(kModelFilters); ++i)
        names += cat(i + 1 == std::size(kModelFilters) ? " or '" : ", '", model_filter_name(kModelFilters[i]), "'");
    return names;
}

std::optional<ModelFilter> model_recommended_filter(const ModelFile& model) {
    const auto it = model.fit.find(kViewerFilterKey);
    if (it == model.fit.end() || !it->is_string()) return std::nullopt;
    return parse_model_filter(it->get<std::string>());
}

PlaneModel::PlaneModel(const ModelShape& shape, std::span<const double> planes) : shape_(shape) {
    const uint32_t J = shape.lobes, K = shape.modes;
    require(planes.size() == model_plane_count(shape) * 4, "PlaneModel: ", planes.size(), " plane values for ",
            model_plane_count(shape), " planes");
    alpha_.assign(planes.begin(), planes.begin() + K);
    amplitude_.resize(J);
    centre_.resize(std::size_t{J} * K);
    bandwidth_.resize(std::size_t{J} * K);
    for (uint32_t j = 0; j < J; ++j) {
        const double* lobe = &planes[4 * (1 + std::size_t{j} * (1 + K))];
        amplitude_[j] = {lobe[0], lobe[1], lobe[2]};
        for (uint32_t k = 0; k < K; ++k) {
            const double* c = lobe + 4 * (1 + k);
            const auto xi = smooth_normalize(Vec3T<double>{c[0], c[1], c[2]}, SRBF_XI_EPS);
            centre_[j * K + k] = {xi[0], xi[1], xi[2]};
            bandwidth_[j * K + k] = c[3];
        }
    }
}

Vec3 PlaneModel::operator()(const Vec3& wi, const Vec3& wo) const {
    const uint32_t J = shape_.lobes, K = shape_.modes;
    std::array<Vec3T<double>, SRBF_MAX_MODES> psi;
    for (uint32_t k = 0; k < K; ++k) psi[k] = mode_psi(shape_.reparam, k, alpha_[k], wi, wo);
    Vec3 rgb{0.0};
    for (uint32_t j = 0; j < J; ++j) {
        double exponent = 0;
        for (uint32_t k = 0; k < K; ++k) {
            const Vec3& c = centre_[j * K + k];
            exponent += lobe_exponent_term(bandwidth_[j * K + k], psi[k], Vec3T<double>{c.x, c.y, c.z});
        }
        rgb += amplitude_[j] * std::exp(exponent);
    }
    return rgb;
}

std::vector<double> texel_planes(const ModelFile& model, std::size_t level, uint32_t x, uint32_t y) {
    const ModelLevel& l = model.levels.at(level);
    require(x < l.width && y < l.height, "texel (", x, ", ", y, ") is outside model level ", level, " (", l.width, "x",
            l.height, ")");
    const std::size_t planes = model_plane_count(model.shape), texels = std::size_t{l.width} * l.height,
                      texel = std::size_t{y} * l.width + x;
    std::vector<double> values(planes * 4);
    for (std::size_t p = 0; p < planes; ++p)
        for (std::size_t c = 0; c < 4; ++c) values[p * 4 + c] = l.planes[(p * texels + texel) * 4 + c];
    return values;
}

namespace {

// The sampler's bilinear footprint at (u, v) in one level: the first and second column and row
// (REPEAT) and the second column's and row's weights (texel centres at i + 0.5).
struct Footprint {
    uint32_t x0, x1, y0, y1;
    double wx, wy;
};
Footprint bilinear_footprint(const ModelLevel& l, double u, double v) {
    const double cx = u * l.width - 0.5, cy = v * l.height - 0.5;
    const double fx = std::floor(cx), fy = std::floor(cy);
    auto wrap = [](double i, uint32_t n) {
        const double m = std::fmod(i, double(n));
        return uint32_t(m < 0 ? m + n : m);
    };
    return {wrap(fx, l.width), wrap(fx + 1, l.width), wrap(fy, l.height), wrap(fy + 1, l.height), cx - fx, cy - fy};
}

// The two levels around lod, clamped to the model's, and the coarser one's weight.
struct LevelsAround {
    uint32_t low, high;
    double between;
};
LevelsAround levels_around(const ModelFile& model, double u, double v, double lod) {
    require(!model.levels.empty(), "the model has no levels");
    require(std::isfinite(u) && std::isfinite(v) && std::isfinite(lod), "sampler coordinates must be finite, got (", u, ", ",
            v, ") at LOD ", lod);
    const uint32_t top = uint32_t(model.levels.size() - 1);
    const double clamped = std::clamp(lod, 0.0, double(top));
    const uint32_t low = uint32_t(std::floor(clamped));
    return {low, std::min(low + 1, top), clamped - double(low)};
}

}  // namespace

std::vector<SamplerTap> sampler_taps(const ModelFile& model, double u, double v, double lod) {
    const LevelsAround around = levels_around(model, u, v, lod);
    std::vector<SamplerTap> taps;
    auto level_taps = [&](uint32_t level, double level_weight) {
        if (level_weight <= 0) return;
        const Footprint f = bilinear_footprint(model.levels[level], u, v);
        const SamplerTap candidates[4] = {{level, f.x0, f.y0, (1 - f.wx) * (1 - f.wy)},
                                          {level, f.x1, f.y0, f.wx * (1 - f.wy)},
                                          {level, f.x0, f.y1, (1 - f.wx) * f.wy},
                                          {level, f.x1, f.y1, f.wx * f.wy}};
        for (SamplerTap t : candidates)
            if (t.weight > 0) {
                t.weight *= level_weight;
                taps.push_back(t);
            }
    };
    level_taps(around.low, 1 - around.between);
    if (around.high != around.low) level_taps(around.high, around.between);
    return taps;
}

SamplerTap stochastic_tap(const ModelFile& model, double u, double v, double lod, const TapNumbers& numbers) {
    const LevelsAround around = levels_around(model, u, v, lod);
    const uint32_t level = numbers[2] < around.between ? around.high : around.low;
    const Footprint f = bilinear_footprint(model.levels[level], u, v);
    return {level, numbers[0] < f.wx ? f.x1 : f.x0, numbers[1] < f.wy ? f.y1 : f.y0, 1.0};
}

namespace {
// PCG3D (Jarzynski & Olano 2020), as shaders/viewer_tap_numbers.glsl: 32-bit wrap-around arithmetic.
std::array<uint32_t, 3> pcg3d(std::array<uint32_t, 3> v) {
    for (uint32_t& x : v) x = x * 1664525u + 1013904223u;
    auto mix = [&] {
        v[0] += v[1] * v[2];
        v[1] += v[2] * v[0];
        v[2] += v[0] * v[1];
    };
    mix();
    for (uint32_t& x : v) x ^= x >> 16u;
    mix();
    return v;
}
}  // namespace

TapNumbers progressive_tap_numbers(uint32_t px, uint32_t py, uint32_t frame) {
    static constexpr uint32_t kR3[3] = {0xd1b54a32u, 0xabc98388u, 0x8cb92ba7u};
    const std::array<uint32_t, 3> rotation = pcg3d({px, py, 0u});
    TapNumbers numbers{};
    for (std::size_t i = 0; i < 3; ++i) numbers[i] = double((rotation[i] + frame * kR3[i]) >> 8u) / 16777216.0;
    return numbers;
}

std::vector<double> blended_planes(const ModelFile& model, std::span<const SamplerTap> taps) {
    std::vector<double> blend(model_plane_count(model.shape) * 4, 0.0);
    for (const SamplerTap& t : taps) {
        const std::vector<double> p = texel_planes(model, t.level, t.x, t.y);
        for (std::size_t i = 0; i < blend.size(); ++i) blend[i] += t.weight * p[i];
    }
    return blend;
}

Vec3 filtered_model_value(const ModelFile& model, ModelFilter filter, double u, double v, double lod, const Vec3& wi,
                          const Vec3& wo) {
    const std::vector<SamplerTap> taps = sampler_taps(model, u, v, lod);
    if (filter == ModelFilter::parameters) return glm::max(PlaneModel(model.shape, blended_planes(model, taps))(wi, wo), Vec3(0.0));
    Vec3 rgb{0.0};
    for (const SamplerTap& t : taps)
        rgb += t.weight * glm::max(PlaneModel(model.shape, texel_planes(model, t.level, t.x, t.y))(wi, wo), Vec3(0.0));
    return rgb;
}

}  // namespace btf
