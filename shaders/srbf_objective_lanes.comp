#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
// The same objective and gradient as srbf_objective.comp (see there for the formulas), organised
// for devices that run invocations as SIMD lanes of a CPU (lavapipe): every invocation streams its
// own samples (s = lane, lane + WG, ..., SAMPLE_BLOCK of them per step) and keeps every lobe's
// gradient in its own accumulators, so the hot loop has no barriers and no shared memory; J is a
// specialization constant, so the driver unrolls the lobe loops and the accumulators live at fixed
// places. The workgroup sums the accumulators once per texel: subgroupAdd across lanes, then the
// subgroups' totals one subgroup after another into shared memory. A lane's sequential sums run over
// samples / WG (821 for 6561 samples) terms.
// (On a GPU those per-lane accumulators would spill registers: there srbf_objective.comp, which
// shares the work of a sample chunk through shared memory, is the kernel to use.)
//
// Defines: MODES, REPARAM, DATA_FP16. Specialization constants: 0 LOBES (J), 1 SAMPLE_BLOCK,
// 2 AMPLITUDE_GRADIENT (false: the amplitudes' gradient entries are 0, their accumulators gone). The
// bindings and push constants of srbf_objective.comp (pc.lobes is ignored in favour of LOBES), with
// data, directions and weights read as uniform texel buffers (srbf_objective_io.glsl).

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
// One subgroup of lavapipe's 256-bit lanes: no coroutine switches between subgroups, and the
// accumulators of one workgroup (~8 x 600 floats for J = 20) stay in L1/L2. Measured against 16, 32,
// 64 and 128 (bench_objective, J = 20, K = 3): 5.9e8, 4.7e8, 3.9e8, 2.9e8, 1.2e8 lobe evaluations/s.
#define WG 8

// The per-sample inputs through texel buffers (srbf_objective_io.glsl says why).
#define SRBF_TEXEL_BUFFERS 1
#include "srbf_common.glsl"

layout(constant_id = 0) const int LOBES = 20;
// Samples per lane and step of the sample loop (below), set by the host (LanesSampleBlocks in
// srbf_kernels.h, which says how it was chosen): more samples write each accumulator less often,
// fewer keep fewer values live.
layout(constant_id = 1) const int SAMPLE_BLOCK = 4;
// Whether to differentiate the amplitudes F (Amplitudes in srbf_kernels.h): variable projection
// solves them itself, and without their 3 J accumulators per lane the kernel takes 0.90-0.93 of the time.
layout(constant_id = 2) const bool AMPLITUDE_GRADIENT = true;
layout(local_size_x = WG) in;

#include "srbf_objective_io.glsl"

// The workgroup's sums, in the parameter layout: [0, MODES) mode angles (dE/dalpha), then per lobe
// F (3), per mode xi (3) and lambda (1) (dE/dxi, dE/dlambda); then the objective.
#define SUMS (SRBF_PARAMS(LOBES, MODES) + 1)
shared float sums[SUMS];


void main() {
    uint slot = gl_WorkGroupID.y * pc.slots_per_row + gl_WorkGroupID.x;
    if (slot >= pc.slot_count) return;  // uniform per workgroup
    uint t = gl_LocalInvocationID.x;
    uint P = uint(SRBF_PARAMS(LOBES, MODES));
    uint pbase = slot * P;
    uint dbase = slot_texel[slot] * pc.samples * 3u;

    float mode_a[MODES], mode_b[MODES], d_alpha_du[MODES];
    for (int k = 0; k < MODES; ++k) {
        float alpha = mode_angle(params[pbase + uint(k)], d_alpha_du[k]);
        mode_a[k] = cos(alpha);
        mode_b[k] = sin(alpha);
    }
    vec3 F[LOBES];
    vec3 xi[LOBES][MODES];
    float lambda[LOBES][MODES];
    for (int j = 0; j < LOBES; ++j) {
        uint lb = pbase + uint(SRBF_LOBE_OFFSET(MODES, j));
        F[j] = vec3(params[lb], params[lb + 1u], params[lb + 2u]);
        for (int k = 0; k < MODES; ++k) {
            uint o = lb + 3u + 4u * uint(k);
            float unused_norm, unused_derivative;
            xi[j][k] = smooth_normalize(vec3(params[o], params[o + 1u], params[o + 2u]), float(SRBF_XI_EPS), unused_norm);
            lambda[j][k] = bandwidth(params[o + 3u], unused_derivative);
        }
    }

    float acc_e = 0.0;
    float acc_alpha[MODES];
    vec3 acc_f[LOBES];
    float acc_lambda[LOBES][MODES];
    vec3 acc_xi[LOBES][MODES];
    for (int k = 0; k < MODES; ++k) acc_alpha[k] = 0.0;
    for (int j = 0; j < LOBES; ++j) {
        acc_f[j] = vec3(0.0);
        for (int k = 0; k < MODES; ++k) {
            acc_lambda[j][k] = 0.0;
            acc_xi[j][k] = vec3(0.0);
        }
    }

    // SAMPLE_BLOCK samples per lane and step (s0 + q WG), the gradient's sums mode by mode: each
    // accumulator is read and written once per block rather than once per sample (in a loop whose trip
    // count differs between lanes, every write of a value that lives across steps is a masked store),
    // and a mode's dE/dpsi of the block stays in registers while the lobes stream past. Lanes past the
    // last sample have weight 0 and add 0.
    for (uint s0 = t; s0 < pc.samples; s0 += uint(WG * SAMPLE_BLOCK)) {
        vec3 wi[SAMPLE_BLOCK], wo[SAMPLE_BLOCK], dp[SAMPLE_BLOCK];
        vec3 psi[SAMPLE_BLOCK][MODES], v[SAMPLE_BLOCK][MODES];
        float m[SAMPLE_BLOCK][MODES];
        float g[SAMPLE_BLOCK][LOBES], d_exponent[SAMPLE_BLOCK][LOBES];
        float e_block = 0.0;
        for (int q = 0; q < SAMPLE_BLOCK; ++q) {
            uint s;
            float w = block_sample(s0, q, WG, s);
            wi[q] = sample_light(s);
            wo[q] = sample_view(s);
            for (int k = 0; k < MODES; ++k) psi[q][k] = mode_direction(k, mode_a[k], mode_b[k], wi[q], wo[q], v[q][k], m[q][k]);
            vec3 prediction = vec3(0.0);
            for (int j = 0; j < LOBES; ++j) {
                float exponent = 0.0;
                for (int k = 0; k < MODES; ++k) exponent += lambda[j][k] * (dot(psi[q][k], xi[j][k]) - 1.0);
                g[q][j] = exp(exponent);
                prediction += F[j] * g[q][j];
            }
            uint di = dbase + 3u * s;
            vec3 residual = vec3(data_value(di), data_value(di + 1u), data_value(di + 2u)) - prediction;
            e_block += w * dot(residual, residual);
            dp[q] = -2.0 * w * residual;
            for (int j = 0; j < LOBES; ++j) d_exponent[q][j] = dot(dp[q], F[j]) * g[q][j];
        }
        acc_e += e_block;
        if (AMPLITUDE_GRADIENT)
            for (int j = 0; j < LOBES; ++j) {
                vec3 sum = vec3(0.0);
                for (int q = 0; q < SAMPLE_BLOCK; ++q) sum += dp[q] * g[q][j];
                acc_f[j] += sum;
            }
        for (int k = 0; k < MODES; ++k) {
            vec3 d_psi[SAMPLE_BLOCK];
            for (int q = 0; q < SAMPLE_BLOCK; ++q) d_psi[q] = vec3(0.0);
            for (int j = 0; j < LOBES; ++j) {
                float sum_lambda = 0.0;
                vec3 sum_xi = vec3(0.0);
                for (int q = 0; q < SAMPLE_BLOCK; ++q) {
                    sum_lambda += d_exponent[q][j] * (dot(psi[q][k], xi[j][k]) - 1.0);
                    float dl = d_exponent[q][j] * lambda[j][k];
                    sum_xi += dl * psi[q][k];
                    d_psi[q] += dl * xi[j][k];
                }
                acc_lambda[j][k] += sum_lambda;
                acc_xi[j][k] += sum_xi;
            }
            if (!mode_is_linear(k)) continue;
            float sum_alpha = 0.0;
            for (int q = 0; q < SAMPLE_BLOCK; ++q) {
                vec3 d_v = (d_psi[q] - v[q][k] * (dot(v[q][k], d_psi[q]) / (m[q][k] * m[q][k]))) / m[q][k];
                sum_alpha += dot(d_v, -mode_b[k] * wi[q] + mode_a[k] * wo[q]);
            }
            acc_alpha[k] += sum_alpha;
        }
    }

    // Workgroup sums: first across each subgroup's lanes (in place), then the subgroups' totals into
    // shared memory, one subgroup after another.
    acc_e = subgroupAdd(acc_e);
    for (int k = 0; k < MODES; ++k) acc_alpha[k] = subgroupAdd(acc_alpha[k]);
    for (int j = 0; j < LOBES; ++j) {
        acc_f[j] = subgroupAdd(acc_f[j]);
        for (int k = 0; k < MODES; ++k) {
            acc_xi[j][k] = subgroupAdd(acc_xi[j][k]);
            acc_lambda[j][k] = subgroupAdd(acc_lambda[j][k]);
        }
    }
    for (uint i = t; i < uint(SUMS); i += WG) sums[i] = 0.0;
    barrier();
    for (uint turn = 0u; turn < gl_NumSubgroups; ++turn) {
        if (gl_SubgroupID == turn && subgroupElect()) {
            for (int k = 0; k < MODES; ++k) sums[k] += acc_alpha[k];
            for (int j = 0; j < LOBES; ++j) {
                uint lb = uint(SRBF_LOBE_OFFSET(MODES, j));
                for (int c = 0; c < 3; ++c) sums[lb + uint(c)] += acc_f[j][c];
                for (int k = 0; k < MODES; ++k) {
                    uint o = lb + 3u + 4u * uint(k);
                    for (int c = 0; c < 3; ++c) sums[o + uint(c)] += acc_xi[j][k][c];
                    sums[o + 3u] += acc_lambda[j][k];
                }
            }
            sums[P] += acc_e;
        }
        barrier();
    }

    // Chain (dE/dalpha, dE/dxi, dE/dlambda) to the unconstrained variables, lobe j by invocation j.
    if (t == 0u) {
        objective[slot] = sums[P];
        for (int k = 0; k < MODES; ++k) gradient[pbase + uint(k)] = sums[k] * d_alpha_du[k];
    }
    for (uint jj = t; jj < uint(LOBES); jj += WG) {
        uint lb = uint(SRBF_LOBE_OFFSET(MODES, int(jj)));
        for (int c = 0; c < 3; ++c) gradient[pbase + lb + uint(c)] = sums[lb + uint(c)];
        for (int k = 0; k < MODES; ++k) {
            uint o = lb + 3u + 4u * uint(k);
            vec3 q = vec3(params[pbase + o], params[pbase + o + 1u], params[pbase + o + 2u]);
            float n;
            smooth_normalize(q, float(SRBF_XI_EPS), n);
            vec3 h = vec3(sums[o], sums[o + 1u], sums[o + 2u]);
            vec3 d_q = (h - q * (dot(q, h) / (n * n))) / n;
            float d_lambda_ds;
            bandwidth(params[pbase + o + 3u], d_lambda_ds);
            gradient[pbase + o] = d_q.x;
            gradient[pbase + o + 1u] = d_q.y;
            gradient[pbase + o + 2u] = d_q.z;
            gradient[pbase + o + 3u] = sums[o + 3u] * d_lambda_ds;
        }
    }
}
