// The interface of the kernels that read a tile's data (srbf_objective.comp and
// srbf_objective_lanes.comp, two organisations of the same computation, and srbf_gram.comp, which
// defines SRBF_NO_OBJECTIVE_OUTPUTS and declares its own output): bindings, push constants and the
// data access. The host side is compute/kernels/srbf_kernels.cpp. Needs DATA_FP16 defined.

#ifndef SRBF_TEXEL_BUFFERS
#define SRBF_TEXEL_BUFFERS 0
#endif
#if SRBF_TEXEL_BUFFERS
// The per-sample inputs as uniform texel buffers (the lanes kernels, for CPU devices: lavapipe fetches
// a texel buffer at per-lane indices as one vector gather, a storage buffer lane by lane). Formats:
// data R32_UINT (fp16: two halves per texel) or R32_SFLOAT, directions R32G32B32A32_SFLOAT, weights
// R32_SFLOAT; the host side is compute/kernels/srbf_kernels.cpp.
#if DATA_FP16
layout(set = 0, binding = 0) uniform usamplerBuffer data_packed;
#else
layout(set = 0, binding = 0) uniform samplerBuffer data;
#endif
layout(set = 0, binding = 1) uniform samplerBuffer directions;
layout(set = 0, binding = 2) uniform samplerBuffer weights;
#else
#if DATA_FP16
layout(std430, set = 0, binding = 0) readonly buffer Data { uint data_packed[]; };
#else
layout(std430, set = 0, binding = 0) readonly buffer Data { float data[]; };
#endif
// Per sample: wi at 2s, wo at 2s + 1 (xyz; w unused).
layout(std430, set = 0, binding = 1) readonly buffer Directions { vec4 directions[]; };
layout(std430, set = 0, binding = 2) readonly buffer Weights { float weights[]; };
#endif
layout(std430, set = 0, binding = 3) readonly buffer Params { float params[]; };
// Per batch slot: the index of its texel in the data buffer.
layout(std430, set = 0, binding = 4) readonly buffer Slots { uint slot_texel[]; };
#ifndef SRBF_NO_OBJECTIVE_OUTPUTS
layout(std430, set = 0, binding = 5) writeonly buffer Objective { float objective[]; };
layout(std430, set = 0, binding = 6) writeonly buffer Gradient { float gradient[]; };
#endif

layout(push_constant) uniform Push {
    uint slot_count;
    uint samples;
    uint lobes;          // J (the lanes kernel takes it as a specialization constant instead)
    uint use_weights;    // 0: every weight is 1
    uint slots_per_row;  // dispatch width: slot = group.y * slots_per_row + group.x
} pc;

// Word i of the data buffer: a value (fp32 data) or two halves (fp16 data).
#if SRBF_TEXEL_BUFFERS && DATA_FP16
uint data_word(uint i) { return texelFetch(data_packed, int(i)).x; }
#elif SRBF_TEXEL_BUFFERS
float data_word(uint i) { return texelFetch(data, int(i)).x; }
#elif DATA_FP16
uint data_word(uint i) { return data_packed[i]; }
#else
float data_word(uint i) { return data[i]; }
#endif

// Value `index` of the data buffer (fp16 data: two halves per uint).
float data_value(uint index) {
#if DATA_FP16
    vec2 pair = unpackHalf2x16(data_word(index >> 1));
    return (index & 1u) == 0u ? pair.x : pair.y;
#else
    return data_word(index);
#endif
}

// Sample s's light and view directions (wi, wo) and weight.
#if SRBF_TEXEL_BUFFERS
vec3 sample_light(uint s) { return texelFetch(directions, int(2u * s)).xyz; }
vec3 sample_view(uint s) { return texelFetch(directions, int(2u * s + 1u)).xyz; }
float sample_weight(uint s) { return texelFetch(weights, int(s)).x; }
#else
vec3 sample_light(uint s) { return directions[2u * s].xyz; }
vec3 sample_view(uint s) { return directions[2u * s + 1u].xyz; }
float sample_weight(uint s) { return weights[s]; }
#endif

// Sample q of a lanes kernel's block that starts at s0 (sample s0 + q stride): sets `s` and returns
// the sample's weight (1 when unweighted). Past the last sample it returns 0 with s = s0, so that
// the lane's reads stay in range and it adds nothing.
float block_sample(uint s0, int q, uint stride, out uint s) {
    uint candidate = s0 + uint(q) * stride;
    bool inside = candidate < pc.samples;
    s = inside ? candidate : s0;
    return !inside ? 0.0 : pc.use_weights != 0u ? sample_weight(s) : 1.0;
}
