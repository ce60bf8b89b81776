#version 450
#extension GL_GOOGLE_include_directive : require
// The viewer's resolve pass: the accumulated average of a progressive render (renderer.h,
// TexelSampling::progressive; RGBA32F, the model's values) onto the shown target, pixel for pixel,
// sRGB-encoded where ENCODE_SRGB (a linear model on an 8-bit target), as srbf_material.frag encodes a
// single frame. Drawn with viewer_texel_space.vert's full-target triangle.
#include "srgb_encode.glsl"

layout(constant_id = 0) const bool ENCODE_SRGB = false;

layout(set = 0, binding = 0) uniform sampler2D accumulated;

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec4 world_tangent;
layout(location = 3) in vec2 texcoord;

layout(location = 0) out vec4 out_color;

void main() {
    vec3 rgb = texelFetch(accumulated, ivec2(gl_FragCoord.xy), 0).rgb;
    out_color = vec4(ENCODE_SRGB ? srgb_encode(rgb) : rgb, 1.0);
}
