// What the viewer's user does to the scene, apart from the window system: mouse drags orbit the
// camera or move the light, the wheel zooms, keys move the light, change the exposure and the
// tiling. The window (window.h) turns GLFW's events into these calls; tests call them directly.
#pragma once

#include "renderer.h"

namespace btf::viewer {

inline constexpr double kDegreesPerPixel = 0.3;  // drags
inline constexpr double kDegreesPerKey = 5.0;    // light keys
inline constexpr double kExposureStep = 1.25;    // per key press
inline constexpr double kMinDistance = 1.3, kMaxDistance = 30;  // camera: outside the unit sphere of the meshes

// A drag of (dx, dy) pixels (right, down) turns the orbit position around the origin: right moves
// it towards decreasing phi (the scene turns with the mouse), down towards decreasing theta. Theta
// stays in [1, 179] degrees, phi in [0, 360).
void drag_orbit(Orbit& orbit, double dx, double dy);
// Wheel steps (positive: towards the scene) scale the camera's distance by 0.9 each, within
// [kMinDistance, kMaxDistance].
void zoom(Orbit& camera, double steps);
// Light keys: d_phi, d_theta in key presses (kDegreesPerKey each); the light may go below the
// horizon (theta up to 179), where it lights nothing.
void move_light(Orbit& light, double d_phi, double d_theta);
// Exposure steps: times kExposureStep per step, within [1e-3, 1e3].
void change_exposure(SceneSettings& scene, double steps);
// Tiling: times 2 per step (negative: halves), within [1/16, 64].
void change_tiling(SceneSettings& scene, int steps);

}  // namespace btf::viewer
