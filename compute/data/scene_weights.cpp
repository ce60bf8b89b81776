#include "data/scene_weights.h"

#include <cmath>
#include <numbers>

#include "base/error.h"

namespace btf {

std::vector<float> scene_weights(std::span<const Vec3> lights, std::span<const Vec3> views, double max_light_deg,
                                 double max_view_deg) {
    require(max_light_deg > 0 && max_light_deg <= 90 && max_view_deg > 0 && max_view_deg <= 90,
            "the maximum light and view angles must lie in (0, 90] degrees, got ", max_light_deg, " and ", max_view_deg);
    require(lights.size() == views.size(), lights.size(), " light directions for ", views.size(), " view directions");
    if (max_light_deg >= 90 && max_view_deg >= 90) return {};
    const double cos_light = std::cos(max_light_deg * std::numbers::pi / 180);
    const double cos_view = std::cos(max_view_deg * std::numbers::pi / 180);
    std::vector<float> weights(lights.size(), 0.0f);
    std::size_t kept = 0;
    for (std::size_t s = 0; s < lights.size(); ++s)
        if (lights[s].z >= cos_light - 1e-9 && views[s].z >= cos_view - 1e-9) weights[s] = 1.0f, ++kept;
    require(kept > 0, "no sample has its light within ", max_light_deg, " and its view within ", max_view_deg,
            " degrees of the normal");
    return weights;
}

}  // namespace btf
