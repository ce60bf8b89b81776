#version 450
#extension GL_GOOGLE_include_directive : require
// Objective E_b (thesis eq. 3.8) and its gradient with respect to every unconstrained parameter,
// for a batch of texels: one workgroup per texel.
//
//   E_b = sum_s w_s sum_c (data[s, c] - sum_j F_jc G_j(s))^2,  G_j(s) = exp(sum_k l_jk (psi_k(s).xi_jk - 1))
//
// Samples are processed in chunks of WG (64). Per chunk:
//   A  thread = sample: psi_k, every lobe's G_j, the residual; G and psi go to shared memory.
//   B  thread = lobe j (J <= 64 = WG, one lobe per thread): the lobe's gradient (F, lambda, xi)
//      summed over the chunk's samples.
//   C  thread = sample: dE/dpsi_k summed over lobes, chained to the mode angles.
// Sums: a thread's per-chunk partial sum (<= 64 terms) is added into its running total with Kahan
// compensation, and per-sample totals are reduced in a shared-memory tree: no float sum runs over
// more than ~100 terms in sequence, so 6561-sample texels keep float accuracy (tested against the
// double twin, srbf_objective in compute/model/srbf_model.cpp).
//
// Defines: MODES (K, 1..4), REPARAM (SRBF_REPARAM_LINEAR | SRBF_REPARAM_MIRROR), DATA_FP16 (data
// as packed half pairs, else float). J is a push constant (1..64).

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
#define WG 64
#if WG != SRBF_MAX_LOBES
#error "one lobe per thread in phase B needs WG == SRBF_MAX_LOBES"
#endif

#include "srbf_common.glsl"

layout(local_size_x = WG) in;

#include "srbf_objective_io.glsl"

shared vec4 lobe_mode[SRBF_MAX_LOBES * MODES];  // xyz: xi_jk, w: lambda_jk
shared vec3 amplitude[SRBF_MAX_LOBES];          // F_j
shared float g_shared[SRBF_MAX_LOBES * WG];     // G_j(s) of the chunk, [j * WG + t]
shared vec3 psi_shared[MODES * WG];             // psi_k(s) of the chunk, [k * WG + t]
shared vec3 d_pred[WG];                         // dE/d(prediction) = -2 w r of the chunk's samples
shared float reduce_buffer[WG];


// Kahan: total += x, keeping the lost low bits in comp.
void kahan_add(inout float total, inout float comp, float x) {
    precise float y = x - comp;
    precise float t = total + y;
    precise float lost = (t - total) - y;
    comp = lost;
    total = t;
}

float workgroup_sum(float value) {
    uint t = gl_LocalInvocationID.x;
    barrier();
    reduce_buffer[t] = value;
    barrier();
    for (uint stride = WG / 2u; stride > 0u; stride >>= 1u) {
        if (t < stride) reduce_buffer[t] += reduce_buffer[t + stride];
        barrier();
    }
    return reduce_buffer[0];
}

void main() {
    uint slot = gl_WorkGroupID.y * pc.slots_per_row + gl_WorkGroupID.x;
    if (slot >= pc.slot_count) return;  // uniform per workgroup
    uint t = gl_LocalInvocationID.x;
    int J = int(pc.lobes);
    uint P = uint(SRBF_PARAMS(J, MODES));
    uint pbase = slot * P;
    uint dbase = slot_texel[slot] * pc.samples * 3u;

    // Mode angles (every thread keeps them) and the lobes' quantities (thread j computes lobe j's).
    float mode_a[MODES], mode_b[MODES], d_alpha_du[MODES];
    for (int k = 0; k < MODES; ++k) {
        float alpha = mode_angle(params[pbase + uint(k)], d_alpha_du[k]);
        mode_a[k] = cos(alpha);
        mode_b[k] = sin(alpha);
    }
    int j = int(t);
    bool owns_lobe = j < J;
    vec3 q[MODES];
    float q_norm[MODES], d_lambda_ds[MODES];
    if (owns_lobe) {
        uint lb = pbase + uint(SRBF_LOBE_OFFSET(MODES, j));
        amplitude[j] = vec3(params[lb], params[lb + 1u], params[lb + 2u]);
        for (int k = 0; k < MODES; ++k) {
            uint o = lb + 3u + 4u * uint(k);
            q[k] = vec3(params[o], params[o + 1u], params[o + 2u]);
            vec3 xi = smooth_normalize(q[k], float(SRBF_XI_EPS), q_norm[k]);
            lobe_mode[j * MODES + k] = vec4(xi, bandwidth(params[o + 3u], d_lambda_ds[k]));
        }
    }
    barrier();

    // Running totals with Kahan compensation.
    float e_total = 0.0, e_comp = 0.0;
    float alpha_total[MODES], alpha_comp[MODES];
    vec3 f_total = vec3(0.0), f_comp = vec3(0.0);
    float lambda_total[MODES], lambda_comp[MODES];
    vec3 xi_total[MODES], xi_comp[MODES];
    for (int k = 0; k < MODES; ++k) {
        alpha_total[k] = 0.0; alpha_comp[k] = 0.0;
        lambda_total[k] = 0.0; lambda_comp[k] = 0.0;
        xi_total[k] = vec3(0.0); xi_comp[k] = vec3(0.0);
    }

    for (uint c0 = 0u; c0 < pc.samples; c0 += WG) {
        uint s = c0 + t;
        bool has_sample = s < pc.samples;
        // --- A: thread = sample ---
        vec3 v[MODES];
        float m[MODES];
        float w = 0.0;
        if (has_sample) {
            w = pc.use_weights != 0u ? sample_weight(s) : 1.0;
            vec3 wi = sample_light(s), wo = sample_view(s);
            vec3 psi[MODES];
            for (int k = 0; k < MODES; ++k) {
                psi[k] = mode_direction(k, mode_a[k], mode_b[k], wi, wo, v[k], m[k]);
                psi_shared[k * WG + int(t)] = psi[k];
            }
            vec3 prediction = vec3(0.0);
            for (int l = 0; l < J; ++l) {
                float exponent = 0.0;
                for (int k = 0; k < MODES; ++k) {
                    vec4 xl = lobe_mode[l * MODES + k];
                    exponent += xl.w * (dot(psi[k], xl.xyz) - 1.0);
                }
                float g = exp(exponent);
                g_shared[l * WG + int(t)] = g;
                prediction += amplitude[l] * g;
            }
            uint di = dbase + 3u * s;
            vec3 residual = vec3(data_value(di), data_value(di + 1u), data_value(di + 2u)) - prediction;
            kahan_add(e_total, e_comp, w * dot(residual, residual));
            d_pred[t] = -2.0 * w * residual;
        } else {
            d_pred[t] = vec3(0.0);
            for (int l = 0; l < J; ++l) g_shared[l * WG + int(t)] = 0.0;
            for (int k = 0; k < MODES; ++k) psi_shared[k * WG + int(t)] = vec3(0.0);
        }
        barrier();

        // --- B: thread = lobe ---
        if (owns_lobe) {
            vec3 f_chunk = vec3(0.0);
            float lambda_chunk[MODES];
            vec3 xi_chunk[MODES];
            for (int k = 0; k < MODES; ++k) { lambda_chunk[k] = 0.0; xi_chunk[k] = vec3(0.0); }
            vec3 F = amplitude[j];
            uint count = min(uint(WG), pc.samples - c0);
            for (uint u = 0u; u < count; ++u) {
                float g = g_shared[j * WG + int(u)];
                vec3 dp = d_pred[u];
                f_chunk += dp * g;
                float d_exponent = dot(dp, F) * g;
                for (int k = 0; k < MODES; ++k) {
                    vec4 xl = lobe_mode[j * MODES + k];
                    vec3 psi = psi_shared[k * WG + int(u)];
                    lambda_chunk[k] += d_exponent * (dot(psi, xl.xyz) - 1.0);
                    xi_chunk[k] += (d_exponent * xl.w) * psi;
                }
            }
            for (int i = 0; i < 3; ++i) kahan_add(f_total[i], f_comp[i], f_chunk[i]);
            for (int k = 0; k < MODES; ++k) {
                kahan_add(lambda_total[k], lambda_comp[k], lambda_chunk[k]);
                for (int i = 0; i < 3; ++i) kahan_add(xi_total[k][i], xi_comp[k][i], xi_chunk[k][i]);
            }
        }

        // --- C: thread = sample ---
        if (has_sample) {
            vec3 dp = d_pred[t];
            vec3 wi = sample_light(s), wo = sample_view(s);
            vec3 d_psi[MODES];
            for (int k = 0; k < MODES; ++k) d_psi[k] = vec3(0.0);
            for (int l = 0; l < J; ++l) {
                float d_exponent = dot(dp, amplitude[l]) * g_shared[l * WG + int(t)];
                for (int k = 0; k < MODES; ++k) {
                    vec4 xl = lobe_mode[l * MODES + k];
                    d_psi[k] += (d_exponent * xl.w) * xl.xyz;
                }
            }
            for (int k = 0; k < MODES; ++k) {
                if (!mode_is_linear(k)) continue;
                // psi = v / m: dE/dv = (h - v (v.h) / m^2) / m; dv/dalpha = -b wi + a wo
                vec3 d_v = (d_psi[k] - v[k] * (dot(v[k], d_psi[k]) / (m[k] * m[k]))) / m[k];
                kahan_add(alpha_total[k], alpha_comp[k], dot(d_v, -mode_b[k] * wi + mode_a[k] * wo));
            }
        }
        barrier();  // the next chunk overwrites the shared arrays
    }

    // Lobe gradients: chained from (F, xi, lambda) to (F, q, s) by the owning thread.
    if (owns_lobe) {
        uint lb = pbase + uint(SRBF_LOBE_OFFSET(MODES, j));
        gradient[lb] = f_total.x;
        gradient[lb + 1u] = f_total.y;
        gradient[lb + 2u] = f_total.z;
        for (int k = 0; k < MODES; ++k) {
            uint o = lb + 3u + 4u * uint(k);
            vec3 h = xi_total[k];
            // xi = q / n: dE/dq = (h - q (q.h) / n^2) / n
            vec3 d_q = (h - q[k] * (dot(q[k], h) / (q_norm[k] * q_norm[k]))) / q_norm[k];
            gradient[o] = d_q.x;
            gradient[o + 1u] = d_q.y;
            gradient[o + 2u] = d_q.z;
            gradient[o + 3u] = lambda_total[k] * d_lambda_ds[k];
        }
    }
    float e = workgroup_sum(e_total);
    if (t == 0u) objective[slot] = e;
    for (int k = 0; k < MODES; ++k) {
        float d = workgroup_sum(alpha_total[k]);
        if (t == 0u) gradient[pbase + uint(k)] = d * d_alpha_du[k];
    }
}
