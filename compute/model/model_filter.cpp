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

std::vector<SamplerTap> sampler_taps(const ModelFile& model, double u, double v, double lod) {
    require(!model.levels.empty(), "the model has no levels");
    require(std::isfinite(u) && std::isfinite(v) && std::isfinite(lod), "sampler coordinates must be finite, got (", u, ", ",
            v, ") at LOD ", lod);
    const double top = double(model.levels.size() - 1), clamped = std::clamp(lod, 0.0, top);
    const uint32_t low = uint32_t(std::floor(clamped));
    const double between = clamped - double(low);
    std::vector<SamplerTap> taps;
    auto level_taps = [&](uint32_t level, double level_weight) {
        if (level_weight <= 0) return;
        const ModelLevel& l = model.levels[level];
        // The sampler's texel coordinates: centres at i + 0.5, REPEAT addressing.
        const double cx = u * l.width - 0.5, cy = v * l.height - 0.5;
        const double fx = std::floor(cx), fy = std::floor(cy);
        const double wx = cx - fx, wy = cy - fy;
        auto wrap = [](double i, uint32_t n) {
            const double m = std::fmod(i, double(n));
            return uint32_t(m < 0 ? m + n : m);
        };
        const uint32_t x0 = wrap(fx, l.width), x1 = wrap(fx + 1, l.width), y0 = wrap(fy, l.height), y1 = wrap(fy + 1, l.height);
        const SamplerTap candidates[4] = {{level, x0, y0, (1 - wx) * (1 - wy)},
                                          {level, x1, y0, wx * (1 - wy)},
                                          {level, x0, y1, (1 - wx) * wy},
                                          {level, x1, y1, wx * wy}};
        for (SamplerTap t : candidates)
            if (t.weight > 0) {
                t.weight *= level_weight;
                taps.push_back(t);
            }
    };
    level_taps(low, 1 - between);
    if (low + 1 < model.levels.size()) level_taps(low + 1, between);
    return taps;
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
