#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
// The amplitudes' normal equations of srbf_gram.comp (see there for the output layout), organised
// for CPU devices like srbf_objective_lanes.comp: one subgroup-sized workgroup per texel, every
// invocation streams its own samples and keeps every entry of A and B in its own accumulators (J a
// specialization constant, so the loops unroll), one subgroupAdd per entry at the end.
// Defines: MODES, REPARAM, DATA_FP16, GRAM_UNROLLED (below). Specialization constants: 0 LOBES (J), 1 SAMPLE_BLOCK.

#include "srbf_layout.h"

#ifndef MODES
#define MODES 3
#endif
#ifndef REPARAM
#define REPARAM SRBF_REPARAM_LINEAR
#endif
#ifndef DATA_FP16
#define DATA_FP16 0
#endif
#ifndef GRAM_UNROLLED
#define GRAM_UNROLLED 0
#endif
#define WG 8
#define SRBF_NO_OBJECTIVE_OUTPUTS

// The per-sample inputs through texel buffers (srbf_objective_io.glsl says why).
#define SRBF_TEXEL_BUFFERS 1
#include "srbf_common.glsl"
#include "srbf_objective_io.glsl"

layout(constant_id = 0) const int LOBES = 20;
// Samples per lane and step of the sample loop (below), as in srbf_objective_lanes.comp.
layout(constant_id = 1) const int SAMPLE_BLOCK = 4;
layout(local_size_x = WG) in;
layout(std430, set = 0, binding = 5) writeonly buffer Gram { float gram[]; };

#define NA (LOBES * (LOBES + 1) / 2)
shared float totals[NA + 3 * LOBES];

// `body` for every entry (j, l <= j) of row j of the lower triangle. With GRAM_UNROLLED (the variant for
// J <= 32) both loops run the full LOBES steps (the bound a constant, the triangle a condition), so
// that the driver unrolls them and a[] stays in registers at constant indices: with the triangular
// bound it does not, the array goes to scratch memory, and the Gram took 3.1x the objective's time
// instead of 0.8x (bench_objective, J = 20). (A specialization-constant branch between the two forms
// keeps the slow one.) Without it the triangular bound: lavapipe (Mesa 22.3) computes garbage for
// the unrolled form at J = 64.
#if GRAM_UNROLLED
#define FOR_ROW(j, l, body) for (int l = 0; l < LOBES; ++l) if (l <= j) body
#else
#define FOR_ROW(j, l, body) for (int l = 0; l <= j; ++l) body
#endif

void main() {
    uint slot = gl_WorkGroupID.y * pc.slots_per_row + gl_WorkGroupID.x;
    if (slot >= pc.slot_count) return;  // uniform per workgroup
    uint t = gl_LocalInvocationID.x;
    uint pbase = slot * uint(SRBF_PARAMS(LOBES, MODES));
    uint dbase = slot_texel[slot] * pc.samples * 3u;

    float mode_a[MODES], mode_b[MODES];
    for (int k = 0; k < MODES; ++k) {
        float unused;
        float alpha = mode_angle(params[pbase + uint(k)], unused);
        mode_a[k] = cos(alpha);
        mode_b[k] = sin(alpha);
    }
    vec3 xi[LOBES][MODES];
    float lambda[LOBES][MODES];
    for (int j = 0; j < LOBES; ++j)
        for (int k = 0; k < MODES; ++k) {
            uint o = pbase + uint(SRBF_LOBE_OFFSET(MODES, j)) + 3u + 4u * uint(k);
            float unused_norm, unused_derivative;
            xi[j][k] = smooth_normalize(vec3(params[o], params[o + 1u], params[o + 2u]), float(SRBF_XI_EPS), unused_norm);
            lambda[j][k] = bandwidth(params[o + 3u], unused_derivative);
        }
    float a[NA];
    vec3 b[LOBES];
    for (int j = 0; j < LOBES; ++j) {
        FOR_ROW(j, l, a[j * (j + 1) / 2 + l] = 0.0);
        b[j] = vec3(0.0);
    }

    // SAMPLE_BLOCK samples per lane and step (s0 + q WG): each accumulator is read and written once per
    // block rather than once per sample (in a loop whose trip count differs between lanes, every
    // write of a value that lives across steps is a masked store). Lanes past the last sample add 0.
    for (uint s0 = t; s0 < pc.samples; s0 += uint(WG * SAMPLE_BLOCK)) {
        float g[SAMPLE_BLOCK][LOBES];
        vec3 d[SAMPLE_BLOCK];
        for (int q = 0; q < SAMPLE_BLOCK; ++q) {
            uint s;
            float root_w = sqrt(block_sample(s0, q, WG, s));
            vec3 wi = sample_light(s), wo = sample_view(s);
            vec3 psi[MODES];
            for (int k = 0; k < MODES; ++k) {
                vec3 v;
                float m;
                psi[k] = mode_direction(k, mode_a[k], mode_b[k], wi, wo, v, m);
            }
            for (int j = 0; j < LOBES; ++j) {
                float exponent = 0.0;
                for (int k = 0; k < MODES; ++k) exponent += lambda[j][k] * (dot(psi[k], xi[j][k]) - 1.0);
                g[q][j] = root_w * exp(exponent);
            }
            uint di = dbase + 3u * s;
            d[q] = root_w * vec3(data_value(di), data_value(di + 1u), data_value(di + 2u));
        }
        for (int j = 0; j < LOBES; ++j) {
            FOR_ROW(j, l, {
                float sum = 0.0;
                for (int q = 0; q < SAMPLE_BLOCK; ++q) sum += g[q][j] * g[q][l];
                a[j * (j + 1) / 2 + l] += sum;
            });
            vec3 sum = vec3(0.0);
            for (int q = 0; q < SAMPLE_BLOCK; ++q) sum += g[q][j] * d[q];
            b[j] += sum;
        }
    }
    // Sums over the subgroups' lanes, then over the subgroups (one after another).
    for (uint i = t; i < uint(NA + 3 * LOBES); i += WG) totals[i] = 0.0;
    barrier();
    for (int j = 0; j < LOBES; ++j) {
        FOR_ROW(j, l, a[j * (j + 1) / 2 + l] = subgroupAdd(a[j * (j + 1) / 2 + l]));
        b[j] = subgroupAdd(b[j]);
    }
    for (uint turn = 0u; turn < gl_NumSubgroups; ++turn) {
        if (gl_SubgroupID == turn && subgroupElect()) {
            for (int j = 0; j < LOBES; ++j) {
                FOR_ROW(j, l, totals[j * (j + 1) / 2 + l] += a[j * (j + 1) / 2 + l]);
                for (int c = 0; c < 3; ++c) totals[NA + 3 * j + c] += b[j][c];
            }
        }
        barrier();
    }
    uint size = uint(NA + 3 * LOBES);
    for (uint i = t; i < size; i += WG) gram[slot * size + i] = totals[i];
}
