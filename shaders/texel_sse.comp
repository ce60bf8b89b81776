#version 450
// Per-texel weighted sum of squared differences between measured data and a reconstruction.
//
//   sse[t] = sum_i w[i / channels] * (data[t * n + i] - recon[t * n + i])^2,   n = values per texel
//
// One workgroup per texel (dispatch x = texel count, y spreads large counts): each invocation sums a
// strided part of the texel's values, then the workgroup reduces the partial sums in a shared-memory
// tree, so no float sum runs over more than n / WORKGROUP_SIZE terms in sequence. The host adds the
// per-texel sums in double. CPU twin: btf::texel_sse_reference (compute/kernels/texel_error.h).
//
// Variants: DATA_FP16=1 reads data as packed half pairs (two values per uint), else as float.

#ifndef DATA_FP16
#define DATA_FP16 0
#endif
#ifndef WORKGROUP_SIZE
#define WORKGROUP_SIZE 256
#endif

layout(local_size_x = WORKGROUP_SIZE) in;

#if DATA_FP16
layout(std430, set = 0, binding = 0) readonly buffer Data { uint data_packed[]; };
#else
layout(std430, set = 0, binding = 0) readonly buffer Data { float data[]; };
#endif
layout(std430, set = 0, binding = 1) readonly buffer Recon { float recon[]; };
layout(std430, set = 0, binding = 2) readonly buffer Weights { float weights[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Result { float sse[]; };

layout(push_constant) uniform Params {
    uint texel_count;
    uint values_per_texel;  // samples * channels
    uint channels;
    uint use_weights;       // 0: every weight is 1 (the weights buffer is not read)
    uint texels_per_row;    // dispatch width: texel = group.y * texels_per_row + group.x
} params;

shared float partial[WORKGROUP_SIZE];

float data_value(uint index) {
#if DATA_FP16
    vec2 pair = unpackHalf2x16(data_packed[index >> 1]);
    return (index & 1u) == 0u ? pair.x : pair.y;
#else
    return data[index];
#endif
}

void main() {
    uint texel = gl_WorkGroupID.y * params.texels_per_row + gl_WorkGroupID.x;
    if (texel >= params.texel_count) return;  // uniform per workgroup: barriers below stay safe
    uint base = texel * params.values_per_texel;

    float sum = 0.0;
    for (uint i = gl_LocalInvocationID.x; i < params.values_per_texel; i += WORKGROUP_SIZE) {
        float r = data_value(base + i) - recon[base + i];
        float w = params.use_weights != 0u ? weights[i / params.channels] : 1.0;
        sum += w * r * r;
    }
    partial[gl_LocalInvocationID.x] = sum;
    barrier();
    for (uint stride = WORKGROUP_SIZE / 2u; stride > 0u; stride >>= 1u) {
        if (gl_LocalInvocationID.x < stride) partial[gl_LocalInvocationID.x] += partial[gl_LocalInvocationID.x + stride];
        barrier();
    }
    if (gl_LocalInvocationID.x == 0u) sse[texel] = partial[0];
}
