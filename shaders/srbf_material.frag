#version 450
#extension GL_GOOGLE_include_directive : require
// The viewer's material: the SRBF model evaluated per pixel (thesis §3.3.6) from its planes in a
// mipmapped 2D texture array (layer 0 the mode angles, then per live lobe its amplitude and one
// (centre, bandwidth) layer per mode: the model file's plane order, pruned lobes left out), so that
// the sampler's trilinear filtering interpolates the parameters across texels and levels.
//
// Mesh mode: the tangent frame per pixel, wi towards the point light and wo towards the eye in it,
// the model times the light's intensity over the squared distance. Texel space (TEXEL_SPACE): one
// (wi, wo) pair for every pixel, the level given, no light falloff: the dataset's view of the flat
// sample. Light or eye below the surface costs nothing: black, no lobe evaluated.
// Output: the model's value (clamped at 0) times the exposure, sRGB-encoded when ENCODE_SRGB (a model
// of linear values shown on an 8-bit target); the model's own values otherwise.
//
// Defines: MODES, REPARAM (variants); specialization constants: LOBES (the live lobe count: the
// loop bound), TEXEL_SPACE, ENCODE_SRGB. CPU twin: srbf_predict (compute/srbf_model.h), which the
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

layout(set = 0, binding = 0) uniform sampler2DArray planes;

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
        uv = texcoord;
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
    if (wi.z > 0.0 && wo.z > 0.0) {
        vec4 alpha = textureLod(planes, vec3(uv, 0.0), lod);
        vec3 psi[MODES];
        for (int k = 0; k < MODES; ++k) psi[k] = mode_psi(k, alpha[k], wi, wo);
        for (int j = 0; j < LOBES; ++j) {
            float layer = float(1 + j * (1 + MODES));
            vec4 centre_bandwidth[MODES];
            for (int k = 0; k < MODES; ++k) {
                vec4 c = textureLod(planes, vec3(uv, layer + float(1 + k)), lod);
                float norm;  // filtering shortens unit centres: renormalise
                centre_bandwidth[k] = vec4(smooth_normalize(c.xyz, float(SRBF_XI_EPS), norm), c.w);
            }
            rgb += textureLod(planes, vec3(uv, layer), lod).rgb * lobe_weight(psi, centre_bandwidth);
        }
        rgb = max(rgb, vec3(0.0)) * irradiance;
    }
    rgb *= frame.settings.x;
    if (ENCODE_SRGB) rgb = srgb_encode(rgb);
    out_color = vec4(rgb, 1.0);
}
