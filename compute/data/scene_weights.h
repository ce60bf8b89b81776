// The sample weights of a scene that only lights and views the material from near its normal: what
// btf-fit's and the server's --max-light-angle / --max-view-angle (max_light_angle, max_view_angle)
// mean. Samples outside get weight 0, so that the fitter's kernels never see them (FitOptions::weights).
#pragma once

#include <span>
#include <vector>

#include "model/directions.h"

namespace btf {

// Per sample (lights[s], views[s]): 1 when its light lies within max_light_deg and its view within
// max_view_deg degrees of the normal (z), else 0. Empty (all samples, FitOptions' "all 1") when both
// angles are 90. Throws btf::Error when an angle is outside (0, 90] or no sample is inside.
std::vector<float> scene_weights(std::span<const Vec3> lights, std::span<const Vec3> views, double max_light_deg,
                                 double max_view_deg);

}  // namespace btf
