#version 450
#extension GL_GOOGLE_include_directive : require
// The point light's small sphere: a flat emissive colour.
#include "viewer_frame.glsl"

// viewer_mesh.vert's outputs, unused here (declared so that the interfaces match).
layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec4 world_tangent;
layout(location = 3) in vec2 texcoord;

layout(location = 0) out vec4 out_color;

void main() { out_color = vec4(1.0, 0.92, 0.6, 1.0); }
