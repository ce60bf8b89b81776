#version 450
#extension GL_GOOGLE_include_directive : require
// The viewer's material: the SRBF model evaluated per pixel (thesis §3.3.6) from its planes in a
// mipmapped 2D texture array, filtered across texels and levels by parameters or by texels
// (FILTER_TEXELS): srbf_material_eval.glsl, which btf-export's standalone shader shares.
//
// Mesh mode: the tangent frame per pixel, wi towards the point light and wo towards the eye in it,
// the model times the light's intensity over the squared distance. Texel space (TEXEL_SPACE): one
// (wi, wo) pair for every pixel, the level given, no light falloff: the dataset's view of the flat
// sample. Light or eye below the surface costs nothing: black, no lobe evaluated.
// Output: the model's value (clamped at 0) times the exposure, sRGB-encoded when ENCODE_SRGB (a model
// of linear values shown on an 8-bit target); the model's own values otherwise.
//
// Defines: MODES, REPARAM (variants); specialization constants: LOBES (the live lobe count: the
// loop bound), TEXEL_SPACE, ENCODE_SRGB, FILTER_TEXELS. CPU twin: srbf_predict (compute/model/srbf_model.h), which the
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

layout(set = 0, binding = 0) uniform sampler2DArray planes;

#include "srbf_material_eval.glsl"

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec4 world_tangent;
layout(location = 3) in vec2 texcoord;

layout(location = 0) out vec4 out_color;

vec3 srgb_encode(vec3 linear) {
    vec3 c = clamp(linear, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

void main() {
    vec2 uv;
    float lod;
    vec3 wi, wo;
    float irradiance;
    if (TEXEL_SPACE) {
        uv = texcoord * frame.texel_view.xy + frame.texel_view.zw;
        lod = frame.settings.z;
        wi = frame.light.xyz;
        wo = frame.camera.xyz;
        irradiance = 1.0;
    } else {
        uv = texcoord * frame.settings.y;
        // The sampler's own LOD, taken here in uniform control flow (derivatives are undefined in the
        // branch below) and then used explicitly for every fetch.
        lod = textureQueryLod(planes, uv).y;
        vec3 n = normalize(world_normal);
        vec3 t = normalize(world_tangent.xyz - n * dot(n, world_tangent.xyz));
        vec3 b = cross(n, t) * world_tangent.w;
        vec3 to_light = frame.light.xyz - world_position;
        float d2 = dot(to_light, to_light);
        vec3 l = to_light * inversesqrt(d2);
        vec3 v = normalize(frame.camera.xyz - world_position);
        wi = vec3(dot(l, t), dot(l, b), dot(l, n));
        wo = vec3(dot(v, t), dot(v, b), dot(v, n));
        irradiance = frame.light.w / d2;
    }
    vec3 rgb = vec3(0.0);
    if (wi.z > 0.0 && wo.z > 0.0) rgb = filtered_model(uv, lod, wi, wo) * irradiance;
    rgb *= frame.settings.x;
    if (ENCODE_SRGB) rgb = srgb_encode(rgb);
    out_color = vec4(rgb, 1.0);
}
