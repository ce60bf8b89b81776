// The interface of the kernels that read a tile's data (srbf_objective.comp and
// srbf_objective_lanes.comp, two organisations of the same computation, and srbf_gram.comp, which
// defines SRBF_NO_OBJECTIVE_OUTPUTS and declares its own output): bindings, push constants and the
// data access. The host side is compute/kernels/srbf_kernels.cpp. Needs DATA_FP16 defined.

#if DATA_FP16
layout(std430, set = 0, binding = 0) readonly buffer Data { uint data_packed[]; };
#else
layout(std430, set = 0, binding = 0) readonly buffer Data { float data[]; };
#endif
// Per sample: wi at 2s, wo at 2s + 1 (xyz; w unused).
layout(std430, set = 0, binding = 1) readonly buffer Directions { vec4 directions[]; };
layout(std430, set = 0, binding = 2) readonly buffer Weights { float weights[]; };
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

// Value `index` of the data buffer (fp16 data: two halves per uint).
float data_value(uint index) {
#if DATA_FP16
    vec2 pair = unpackHalf2x16(data_packed[index >> 1]);
    return (index & 1u) == 0u ? pair.x : pair.y;
#else
    return data[index];
#endif
}
