#include "camera.h"

#include <algorithm>
#include <cmath>

namespace btf::viewer {

namespace {
double wrap_degrees(double d) {
    const double w = std::fmod(d, 360.0);
    return w < 0 ? w + 360.0 : w;
}
}  // namespace

void drag_orbit(Orbit& orbit, double dx, double dy) {
    orbit.phi_deg = wrap_degrees(orbit.phi_deg - dx * kDegreesPerPixel);
    orbit.theta_deg = std::clamp(orbit.theta_deg - dy * kDegreesPerPixel, 1.0, 179.0);
}

void zoom(Orbit& camera, double steps) {
    camera.distance = std::clamp(camera.distance * std::pow(0.9, steps), kMinDistance, kMaxDistance);
}

void move_light(Orbit& light, double d_phi, double d_theta) {
    light.phi_deg = wrap_degrees(light.phi_deg + d_phi * kDegreesPerKey);
    light.theta_deg = std::clamp(light.theta_deg + d_theta * kDegreesPerKey, 1.0, 179.0);
}

void change_exposure(SceneSettings& scene, double steps) {
    scene.exposure = std::clamp(scene.exposure * std::pow(kExposureStep, steps), 1e-3, 1e3);
}

void change_tiling(SceneSettings& scene, int steps) {
    scene.tiling = std::clamp(scene.tiling * std::pow(2.0, steps), 1.0 / 16, 64.0);
}

}  // namespace btf::viewer
