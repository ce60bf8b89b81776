// The SRBF model as a renderer evaluates it from its planes in a mipmapped 2-D array texture (layer 0
// the mode angles, then per live lobe its amplitude and one (centre, bandwidth) layer per mode:
// compute/model/texture_layout.h), filtered across texels and levels in one of two ways (CPU twin:
// compute/model/model_filter.h):
// - parameters (FILTER_TEXELS false): the sampler's trilinear filtering blends the planes and the
//   model is evaluated once;
// - texels (FILTER_TEXELS true): the model is evaluated at each texel the sampler would read
//   (texelFetch, the same weights: bilinear in each of the two levels around the LOD, REPEAT
//   addressing), each value clamped at 0, and the colours are blended: exact where blended
//   parameters describe neither texel.
// Shared by the viewer's fragment shader (srbf_material.frag) and the standalone shader btf-export
// writes (proto/export-format.md). Entry: filtered_model(uv, lod, wi, wo), the model's value at
// texture coordinates uv (REPEAT) and level of detail lod for the light and view directions wi, wo
// (unit, in the tangent frame, pointing away from the surface), clamped at 0.
//
// The including shader defines MODES and REPARAM, includes srbf_layout.h and srbf_common.glsl, and
// declares `int LOBES` (the live lobe count), `bool FILTER_TEXELS` (constants or specialization
// constants) and `sampler2DArray planes` (a repeating, trilinear sampler) before including this.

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

// The sampler's bilinear footprint at uv in level `level`: the level's size, the first (top-left) tap
// and the weights of the second column and row (centres at i + 0.5, REPEAT).
void bilinear_footprint(vec2 uv, int level, out ivec2 size, out ivec2 first, out vec2 w) {
    // Level l's size from level 0's, halved and rounded down as the model's pyramid: lavapipe's
    // compute shaders answer textureSize(planes, l) with level 0's size whatever l (Mesa 22.3).
    size = max(textureSize(planes, 0).xy >> level, ivec2(1));
    vec2 c = fract(uv) * vec2(size) - 0.5;
    vec2 f = floor(c);
    first = ivec2(f);
    w = c - f;
}

// Texel `first` + d of a level of `size`, wrapped (REPEAT: first >= -1, uv being in [0, 1)).
ivec2 repeated_texel(ivec2 first, ivec2 d, ivec2 size) { return (first + d + size) % size; }

// The clamped model of one texel as stored.
vec3 texel_model(ivec2 texel, int level, vec3 wi, vec3 wo) {
    return max(model_value(Lookup(true, vec2(0.0), 0.0, texel, level), wi, wo), vec3(0.0));
}

// The texels path within one level: the sampler's bilinear taps, each texel's model clamped at 0,
// blended; taps of zero weight cost nothing.
vec3 bilinear_texels(vec2 uv, int level, vec3 wi, vec3 wo) {
    ivec2 size, first;
    vec2 w;
    bilinear_footprint(uv, level, size, first, w);
    vec3 rgb = vec3(0.0);
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            float weight = (dx == 1 ? w.x : 1.0 - w.x) * (dy == 1 ? w.y : 1.0 - w.y);
            if (weight > 0.0) rgb += weight * texel_model(repeated_texel(first, ivec2(dx, dy), size), level, wi, wo);
        }
    return rgb;
}

// The two levels around lod (clamped to the model's) and the weight of the coarser one.
void levels_around(float lod, out int low, out int high, out float between) {
#ifdef SRBF_LEVELS
    int top = SRBF_LEVELS - 1;  // GLSL ES 3.00 (WebGL2) has no textureQueryLevels: btf-export states the count
#else
    int top = textureQueryLevels(planes) - 1;
#endif
    float l = clamp(lod, 0.0, float(top));
    low = int(floor(l));
    high = min(low + 1, top);
    between = l - float(low);
}

#ifdef SRBF_STOCHASTIC_TAPS
// The texels path, one tap per pixel and frame (the viewer's progressive sampling, where the including
// shader defines SRBF_STOCHASTIC_TAPS, `bool STOCHASTIC_TAPS` and `vec3 stochastic_tap_numbers()`,
// three numbers in [0, 1)): of the taps filtered_model blends, the one that the numbers choose with
// probability its weight (the coarser level where z < its weight, then the second column where
// x < w.x, the second row where y < w.y), its model clamped at 0. Frames whose numbers cover [0, 1)^3
// evenly average to the texels path. CPU twin: stochastic_tap (compute/model/model_filter.h).
vec3 one_texel(vec2 uv, float lod, vec3 wi, vec3 wo, vec3 u) {
    int low, high;
    float between;
    levels_around(lod, low, high, between);
    int level = u.z < between ? high : low;
    ivec2 size, first;
    vec2 w;
    bilinear_footprint(uv, level, size, first, w);
    ivec2 d = ivec2(u.x < w.x ? 1 : 0, u.y < w.y ? 1 : 0);
    return texel_model(repeated_texel(first, d, size), level, wi, wo);
}
#endif

// The value shown at (uv, lod) with the chosen filtering, clamped at 0.
vec3 filtered_model(vec2 uv, float lod, vec3 wi, vec3 wo) {
    if (!FILTER_TEXELS) return max(model_value(Lookup(false, uv, lod, ivec2(0), 0), wi, wo), vec3(0.0));
#ifdef SRBF_STOCHASTIC_TAPS
    if (STOCHASTIC_TAPS) return one_texel(uv, lod, wi, wo, stochastic_tap_numbers());
#endif
    int low, high;
    float between;
    levels_around(lod, low, high, between);
    vec3 rgb = (1.0 - between) * bilinear_texels(uv, low, wi, wo);
    if (between > 0.0) rgb += between * bilinear_texels(uv, high, wi, wo);
    return rgb;
}
