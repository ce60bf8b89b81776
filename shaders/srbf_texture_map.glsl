// A surface larger than the sample, through a texture map (btf-texture's index map,
// proto/texture-map.md): every texel of the map names the exemplar (model) texel whose model it
// shows. CPU twin: map_lookup (compute/texture_map/texture_map.h), which the viewer's tests compare
// renders with.
//
// The including shader declares `usampler2D texture_map` (the map's X, Y as R32G32_UINT, read by
// texelFetch) and `sampler2DArray planes` (the model's planes: level 0 is the exemplar) and defines
// SRBF_TEXTURE_MAP before including this; without SRBF_TEXTURE_MAP the text is left out (btf-export's
// standalone shader carries it for renderers that bind a map). GLSL 4.50 and GLSL ES 3.00 alike.
#ifdef SRBF_TEXTURE_MAP

// The exemplar coordinates (the model's uv, in [0, 1)) of the surface's coordinates uv (the map
// repeats): the map's texel t under uv, the exemplar texel it names, and uv's position within t
// carried over, so that within a texel the exemplar is read (and filtered) as it is.
vec2 exemplar_uv(vec2 uv) {
    ivec2 size = textureSize(texture_map, 0);
    vec2 m = fract(uv) * vec2(size);
    vec2 t = min(floor(m), vec2(size - 1));  // fract just below 1 may round up to the map's size
    uvec2 e = texelFetch(texture_map, ivec2(t), 0).xy;
    return (vec2(e) + (m - t)) / vec2(textureSize(planes, 0).xy);
}

// The surface's coordinates scaled as the exemplar's, without the map's jumps: one map texel is one
// exemplar texel. Their derivatives give the level of detail (textureQueryLod), which the map's own
// neighbours, naming distant exemplar texels, must not.
vec2 continuous_exemplar_uv(vec2 uv) { return uv * vec2(textureSize(texture_map, 0)) / vec2(textureSize(planes, 0).xy); }
#endif  // SRBF_TEXTURE_MAP
