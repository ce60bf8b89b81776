#version 450
#extension GL_GOOGLE_include_directive : require
// The viewer's material: the SRBF model evaluated per pixel (thesis §3.3.6) from its planes in a
// mipmapped 2D texture array (layer 0 the mode angles, then per live lobe its amplitude and one
// (centre, bandwidth) layer per mode: the model file's plane order, pruned lobes left out), filtered
// across texels and levels in one of two ways (FILTER_TEXELS; CPU twin: compute/model/model_filter.h):
// - parameters: the sampler's trilinear filtering blends the planes and the model is evaluated once;
// - texels: the model is evaluated at each texel the sampler would read (texelFetch, the same
//   weights: bilinear in each of the two levels around the LOD, REPEAT addressing), each value
//   clamped at 0, and the colours are blended: exact where blended parameters describe neither texel.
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

layout(location = 0) in vec3 world_position;
layout(location = 1) in vec3 world_normal;
layout(location = 2) in vec4 world_tangent;
layout(location = 3) in vec2 texcoord;

layout(location = 0) out vec4 out_color;

vec3 srgb_encode(vec3 linear) {
    vec3 c = clamp(linear, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

// Where the model's planes are read: filtered by the sampler at (uv, lod), or (fetch) texel `texel`
// of level `level` as stored.
struct Lookup {
    bool fetch;
    vec2 uv;
    float lod;
    ivec2 texel;
    int level;
};

vec4 plane(Lookup at, int layer) {
    return at.fetch ? texelFetch(planes, ivec3(at.texel, layer), at.level) : textureLod(planes, vec3(at.uv, float(layer)), at.lod);
}

// The model's value (unclamped) from its planes at `at`.
vec3 model_value(Lookup at, vec3 wi, vec3 wo) {
    vec4 alpha = plane(at, 0);
    vec3 psi[MODES];
    for (int k = 0; k < MODES; ++k) psi[k] = mode_psi(k, alpha[k], wi, wo);
    vec3 rgb = vec3(0.0);
    for (int j = 0; j < LOBES; ++j) {
        int layer = 1 + j * (1 + MODES);
        vec4 centre_bandwidth[MODES];
        for (int k = 0; k < MODES; ++k) {
            vec4 c = plane(at, layer + 1 + k);
            float norm;  // filtering shortens unit centres: renormalise
            centre_bandwidth[k] = vec4(smooth_normalize(c.xyz, float(SRBF_XI_EPS), norm), c.w);
        }
        rgb += plane(at, layer).rgb * lobe_weight(psi, centre_bandwidth);
    }
    return rgb;
}

// The texels path within one level: the sampler's bilinear taps (centres at i + 0.5, REPEAT), each
// texel's model clamped at 0, blended; taps of zero weight cost nothing.
vec3 bilinear_texels(vec2 uv, int level, vec3 wi, vec3 wo) {
    ivec2 size = textureSize(planes, level).xy;
    vec2 c = fract(uv) * vec2(size) - 0.5;
    vec2 first = floor(c);
    vec2 w = c - first;
    vec3 rgb = vec3(0.0);
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            float weight = (dx == 1 ? w.x : 1.0 - w.x) * (dy == 1 ? w.y : 1.0 - w.y);
            if (weight > 0.0) {
                ivec2 t = (ivec2(first) + ivec2(dx, dy) + size) % size;  // REPEAT: first >= -1 (uv in [0, 1))
                rgb += weight * max(model_value(Lookup(true, uv, 0.0, t, level), wi, wo), vec3(0.0));
            }
        }
    return rgb;
}

// The value shown at (uv, lod) with the chosen filtering, clamped at 0.
vec3 filtered_model(vec2 uv, float lod, vec3 wi, vec3 wo) {
    if (!FILTER_TEXELS) return max(model_value(Lookup(false, uv, lod, ivec2(0), 0), wi, wo), vec3(0.0));
    int top = textureQueryLevels(planes) - 1;
    float l = clamp(lod, 0.0, float(top));
    int low = int(floor(l));
    float between = l - float(low);
    vec3 rgb = (1.0 - between) * bilinear_texels(uv, low, wi, wo);
    if (between > 0.0) rgb += between * bilinear_texels(uv, min(low + 1, top), wi, wo);
    return rgb;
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
