#version 450
#extension GL_GOOGLE_include_directive : require
// The entry point through which btf-export's HLSL is made (compute/CMakeLists.txt: glslang, then
// spirv-cross --hlsl): srbf_material_eval.glsl's filtered_model called with its inputs as varyings,
// so that every function it needs is kept. LOBES, FILTER_TEXELS and MAPPED stay specialization
// constants, which spirv-cross turns into SPIRV_CROSS_CONSTANT_ID_0, _1 and _2 macros that the export
// defines. MAPPED: the uv given are the surface's, read through a texture map (srbf_texture_map.glsl's
// exemplar_uv); the caller gives the level of detail of the continuous coordinates.
// MODES and REPARAM are the variant's defines, as for the viewer's srbf_material.frag.
#include "srbf_layout.h"

#ifndef MODES
#define MODES 3
#endif
#ifndef REPARAM
#define REPARAM SRBF_REPARAM_LINEAR
#endif

#include "srbf_common.glsl"

layout(constant_id = 0) const int LOBES = 1;
layout(constant_id = 1) const bool FILTER_TEXELS = true;
layout(constant_id = 2) const bool MAPPED = false;

layout(set = 0, binding = 0) uniform sampler2DArray planes;
layout(set = 0, binding = 1) uniform usampler2D texture_map;  // read only when MAPPED
#define SRBF_TEXTURE_MAP

#include "srbf_material_eval.glsl"
#include "srbf_texture_map.glsl"

// Named so that they take no name a user's shader is likely to have (they become HLSL globals).
layout(location = 0) in vec3 srbf_entry_uv_lod;
layout(location = 1) in vec3 srbf_entry_wi;
layout(location = 2) in vec3 srbf_entry_wo;
layout(location = 0) out vec4 srbf_entry_colour;

void main() {
    vec2 uv = MAPPED ? exemplar_uv(srbf_entry_uv_lod.xy) : srbf_entry_uv_lod.xy;
    srbf_entry_colour = vec4(filtered_model(uv, srbf_entry_uv_lod.z, srbf_entry_wi, srbf_entry_wo), 1.0);
}
