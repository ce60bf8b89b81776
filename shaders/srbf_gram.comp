#version 450
#extension GL_GOOGLE_include_directive : require
// The normal equations of the amplitudes, for variable projection: per texel
//   A[j][l] = sum_s w_s G_j(s) G_l(s)      (lower triangle, j >= l, row-major: index j (j + 1) / 2 + l)
//   B[j][c] = sum_s w_s G_j(s) data[s, c]
// out[slot * (J (J + 1) / 2 + 3 J) + ...]: A's triangle, then B row-major. The host solves A F = B.
// One workgroup per texel; per chunk of 32 samples, threads over samples put sqrt(w) G into shared memory,
// then threads over the entries of A and B (each entry owned by one thread, its running sum in
// shared memory) add the chunk. CPU twin: srbf_gram (compute/fit/em_start.h).
// Defines: MODES, REPARAM, DATA_FP16. J is the push constant `lobes`.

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
#define WG 32  // keeps G of a chunk of 32 samples and every sum of J = 64 within 32 KiB of shared memory
#define SRBF_NO_OBJECTIVE_OUTPUTS

#include "srbf_common.glsl"
#include "srbf_objective_io.glsl"

layout(local_size_x = WG) in;
layout(std430, set = 0, binding = 5) writeonly buffer Gram { float gram[]; };

#define MAX_ENTRIES (SRBF_MAX_LOBES * (SRBF_MAX_LOBES + 1) / 2 + 3 * SRBF_MAX_LOBES)
shared vec4 lobe_mode[SRBF_MAX_LOBES * MODES];  // xyz: xi_jk, w: lambda_jk
shared float g_shared[SRBF_MAX_LOBES * WG];     // sqrt(w_s) G_j(s) of the chunk, [j * WG + t]
shared vec3 d_shared[WG];                       // sqrt(w_s) data of the chunk's samples
shared float sums[MAX_ENTRIES];

void main() {
    uint slot = gl_WorkGroupID.y * pc.slots_per_row + gl_WorkGroupID.x;
    if (slot >= pc.slot_count) return;  // uniform per workgroup
    uint t = gl_LocalInvocationID.x;
    int J = int(pc.lobes);
    uint pbase = slot * uint(SRBF_PARAMS(J, MODES));
    uint dbase = slot_texel[slot] * pc.samples * 3u;
    uint NA = uint(J * (J + 1) / 2), NE = NA + 3u * uint(J);

    float mode_a[MODES], mode_b[MODES];
    for (int k = 0; k < MODES; ++k) {
        float unused;
        float alpha = mode_angle(params[pbase + uint(k)], unused);
        mode_a[k] = cos(alpha);
        mode_b[k] = sin(alpha);
    }
    for (int j = int(t); j < J; j += WG) {
        uint lb = pbase + uint(SRBF_LOBE_OFFSET(MODES, j));
        for (int k = 0; k < MODES; ++k) {
            uint o = lb + 3u + 4u * uint(k);
            float unused_norm, unused_derivative;
            vec3 xi = smooth_normalize(vec3(params[o], params[o + 1u], params[o + 2u]), float(SRBF_XI_EPS), unused_norm);
            lobe_mode[j * MODES + k] = vec4(xi, bandwidth(params[o + 3u], unused_derivative));
        }
    }
    for (uint e = t; e < NE; e += WG) sums[e] = 0.0;
    barrier();

    for (uint c0 = 0u; c0 < pc.samples; c0 += WG) {
        uint s = c0 + t;
        if (s < pc.samples) {
            float root_w = pc.use_weights != 0u ? sqrt(sample_weight(s)) : 1.0;
            vec3 wi = sample_light(s), wo = sample_view(s);
            vec3 psi[MODES];
            for (int k = 0; k < MODES; ++k) {
                vec3 v;
                float m;
                psi[k] = mode_direction(k, mode_a[k], mode_b[k], wi, wo, v, m);
            }
            for (int j = 0; j < J; ++j) {
                float exponent = 0.0;
                for (int k = 0; k < MODES; ++k) {
                    vec4 xl = lobe_mode[j * MODES + k];
                    exponent += xl.w * (dot(psi[k], xl.xyz) - 1.0);
                }
                g_shared[j * WG + int(t)] = root_w * exp(exponent);
            }
            uint di = dbase + 3u * s;
            d_shared[t] = root_w * vec3(data_value(di), data_value(di + 1u), data_value(di + 2u));
        } else {
            for (int j = 0; j < J; ++j) g_shared[j * WG + int(t)] = 0.0;
            d_shared[t] = vec3(0.0);
        }
        barrier();
        uint count = min(uint(WG), pc.samples - c0);
        for (uint e = t; e < NE; e += WG) {
            float sum = 0.0;
            if (e < NA) {
                int j = int((sqrt(8.0 * float(e) + 1.0) - 1.0) * 0.5);
                // Guard the float square root's rounding at triangle boundaries.
                if (uint((j + 1) * (j + 2) / 2) <= e) ++j;
                if (uint(j * (j + 1) / 2) > e) --j;
                int l = int(e) - j * (j + 1) / 2;
                for (uint u = 0u; u < count; ++u) sum += g_shared[j * WG + int(u)] * g_shared[l * WG + int(u)];
            } else {
                uint q = e - NA;
                int j = int(q / 3u), c = int(q % 3u);
                for (uint u = 0u; u < count; ++u) sum += g_shared[j * WG + int(u)] * d_shared[u][c];
            }
            sums[e] += sum;
        }
        barrier();
    }
    for (uint e = t; e < NE; e += WG) gram[slot * NE + e] = sums[e];
}
