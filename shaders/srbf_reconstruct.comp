#version 450
#extension GL_GOOGLE_include_directive : require
// Evaluates SRBF models for arbitrary direction pairs: out[(pair * slot_count + slot) * 3 + c] is
// texel `slot`'s RGB value at pair `pair`, so every pair's values form an image of the batch. For
// reports, held-out errors and the viewer's tests. One invocation per (pair, slot).
// With clamp_negative, predictions are clamped at 0 (what a renderer shows; negative lobes can make
// a sum dip below 0); without, they are the model's values, as the objective sees them.
// Defines: MODES, REPARAM. J is a push constant. CPU twin: srbf_predict (compute/model/srbf_model.h).

#include "srbf_layout.h"

#ifndef MODES
#define MODES 3
#endif
#ifndef REPARAM
#define REPARAM SRBF_REPARAM_LINEAR
#endif

#include "srbf_common.glsl"

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = 0) readonly buffer Params { float params[]; };
// Per pair: wi at 2p, wo at 2p + 1.
layout(std430, set = 0, binding = 1) readonly buffer Directions { vec4 directions[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Output { float result[]; };

layout(push_constant) uniform Push {
    uint slot_count;
    uint pair_count;
    uint lobes;
    uint clamp_negative;
    uint items_per_row;  // dispatch width in invocations: item = group.y * items_per_row + global x
} pc;

void main() {
    uint item = gl_WorkGroupID.y * pc.items_per_row + gl_GlobalInvocationID.x;
    if (item >= pc.slot_count * pc.pair_count) return;
    uint pair = item / pc.slot_count, slot = item % pc.slot_count;
    int J = int(pc.lobes);
    uint pbase = slot * uint(SRBF_PARAMS(J, MODES));
    vec3 wi = directions[2u * pair].xyz, wo = directions[2u * pair + 1u].xyz;
    vec3 psi[MODES];
    for (int k = 0; k < MODES; ++k) {
        float unused_derivative;
        psi[k] = mode_psi(k, mode_angle(params[pbase + uint(k)], unused_derivative), wi, wo);
    }
    vec3 rgb = vec3(0.0);
    for (int j = 0; j < J; ++j) {
        uint lb = pbase + uint(SRBF_LOBE_OFFSET(MODES, j));
        vec4 centre_bandwidth[MODES];
        for (int k = 0; k < MODES; ++k) {
            uint o = lb + 3u + 4u * uint(k);
            float unused_derivative, norm;
            centre_bandwidth[k] = vec4(smooth_normalize(vec3(params[o], params[o + 1u], params[o + 2u]), float(SRBF_XI_EPS), norm),
                                       bandwidth(params[o + 3u], unused_derivative));
        }
        rgb += vec3(params[lb], params[lb + 1u], params[lb + 2u]) * lobe_weight(psi, centre_bandwidth);
    }
    if (pc.clamp_negative != 0u) rgb = max(rgb, vec3(0.0));
    uint o = item * 3u;
    result[o] = rgb.x;
    result[o + 1u] = rgb.y;
    result[o + 2u] = rgb.z;
}
