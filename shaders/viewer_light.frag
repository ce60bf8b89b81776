#version 450
#extension GL_GOOGLE_include_directive : require
// The point light's small sphere: a flat emissive colour, as shown on the target. Where the renderer
// sRGB-encodes after this pass (a progressive accumulation of a linear model on an 8-bit target:
// viewer_resolve.frag), the colour is written decoded so that it shows the same.
#include "viewer_frame.glsl"

layout(constant_id = 6) const bool ENCODED_AFTER = false;

// viewer_mesh.vert's outputs, unused here (declared so that the interfaces match).
layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec4 world_tangent;
layout(location = 3) in vec2 texcoord;

layout(location = 0) out vec4 out_color;

void main() {
    const vec3 shown = vec3(1.0, 0.92, 0.6);
    out_color = vec4(ENCODED_AFTER ? pow((shown + 0.055) / 1.055, vec3(2.4)) : shown, 1.0);  // no channel under 0.04045
}
