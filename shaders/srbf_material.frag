#version 450
#extension GL_GOOGLE_include_directive : require
// The viewer's material: the SRBF model evaluated per pixel (thesis §3.3.6) from its planes in a
// mipmapped 2D texture array, filtered across texels and levels by parameters or by texels
// (FILTER_TEXELS): srbf_material_eval.glsl, which btf-export's standalone shader shares.
//
// Mesh mode: the tangent frame per pixel, wi towards the point light and wo towards the eye in it,
// the model times the light's intensity over the squared distance (srbf_point_light.glsl, which the
// dashboard's WebGL2 preview shares through btf-export's text). Texel space (TEXEL_SPACE): one
// (wi, wo) pair for every pixel, the level given, no light falloff: the dataset's view of the flat
// sample. Light or eye below the surface costs nothing: black, no lobe evaluated.
// Through a texture map (MAPPED, srbf_texture_map.glsl): the surface's coordinates are the map's, and
// the model is read at the exemplar coordinates the map gives, at the level of detail of the
// continuous surface coordinates (a mesh) or the level given (texel space, one pixel per map texel).
// Output: the model's value (clamped at 0) times the exposure, sRGB-encoded when ENCODE_SRGB (a model
// of linear values shown on an 8-bit target); the model's own values otherwise.
// Progressive sampling (FILTER_TEXELS and STOCHASTIC_TAPS): one tap per pixel, chosen by
// viewer_tap_numbers.glsl for this pixel and frame.settings.w, the frame's place in the numbers'
// sequence (renderer.h, ProgressiveFrame); the renderer averages the frames (TexelSampling).
//
// Defines: MODES, REPARAM (variants); specialization constants: LOBES (the live lobe count: the
// loop bound), TEXEL_SPACE, ENCODE_SRGB, FILTER_TEXELS, MAPPED, STOCHASTIC_TAPS. CPU twin: srbf_predict (compute/model/srbf_model.h), which the
// tests compare texel-space renders with, and srbf_reconstruct.comp.
#include "srbf_layout.h"

#ifndef MODES
#define MODES 3
#endif
#ifndef REPARAM
#define REPARAM SRBF_REPARAM_LINEAR
#endif

#include "srbf_common.glsl"
#include "viewer_frame.glsl"

layout(constant_id = 0) const int LOBES = 1;
layout(constant_id = 1) const bool TEXEL_SPACE = false;
layout(constant_id = 2) const bool ENCODE_SRGB = false;
layout(constant_id = 3) const bool FILTER_TEXELS = false;
layout(constant_id = 4) const bool MAPPED = false;
layout(constant_id = 5) const bool STOCHASTIC_TAPS = false;

layout(set = 0, binding = 0) uniform sampler2DArray planes;
layout(set = 0, binding = 1) uniform usampler2D texture_map;  // a 1x1 stand-in unless MAPPED
#define SRBF_TEXTURE_MAP

#include "viewer_tap_numbers.glsl"
#define SRBF_STOCHASTIC_TAPS
vec3 stochastic_tap_numbers() { return progressive_tap_numbers(uvec2(gl_FragCoord.xy), uint(frame.settings.w)); }

#include "srbf_material_eval.glsl"
#include "srbf_texture_map.glsl"
#include "srbf_point_light.glsl"
#include "srgb_encode.glsl"

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec4 world_tangent;
layout(location = 3) in vec2 texcoord;

layout(location = 0) out vec4 out_color;

void main() {
    vec3 rgb;
    if (TEXEL_SPACE) {
        vec2 uv = texcoord * frame.texel_view.xy + frame.texel_view.zw;
        if (MAPPED) uv = exemplar_uv(uv);
        vec3 wi = frame.light.xyz, wo = frame.camera.xyz;
        rgb = wi.z > 0.0 && wo.z > 0.0 ? filtered_model(uv, frame.settings.z, wi, wo) : vec3(0.0);
    } else {
        vec2 uv = texcoord * frame.settings.y;
        // The sampler's own LOD, taken here in uniform control flow (derivatives are undefined in
        // point_lit_model's branch) and then used explicitly for every fetch.
        float lod = textureQueryLod(planes, MAPPED ? continuous_exemplar_uv(uv) : uv).y;
        if (MAPPED) uv = exemplar_uv(uv);
        rgb = point_lit_model(uv, lod, world_position, world_normal, world_tangent, frame.camera.xyz, frame.light);
    }
    rgb *= frame.settings.x;
    if (ENCODE_SRGB) rgb = srgb_encode(rgb);
    out_color = vec4(rgb, 1.0);
}
