// The numbers that choose each pixel's tap in the viewer's progressive sampling (srbf_material_eval.glsl,
// one_texel): for pixel `pixel` and frame `frame` of the sequence (renderer.h, ProgressiveFrame), three
// numbers in [0, 1).
// Per pixel a random rotation (PCG3D, Jarzynski & Olano 2020, "Hash Functions for GPU Rendering"),
// per frame the R3 sequence (frame x (1/phi3, 1/phi3^2, 1/phi3^3) mod 1, phi3 the plastic number
// 1.2207...: a low-discrepancy sequence in 3-D), both in 32-bit fixed point, so that N frames pick the
// taps in proportions within ~1/N of their weights and neighbouring pixels do not pick alike.
// The CPU twin, bit for bit, is progressive_tap_numbers (compute/model/model_filter.h).

uvec3 pcg3d(uvec3 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v ^= v >> 16u;
    v.x += v.y * v.z;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    return v;
}

vec3 progressive_tap_numbers(uvec2 pixel, uint frame) {
    const uvec3 r3 = uvec3(0xd1b54a32u, 0xabc98388u, 0x8cb92ba7u);  // (1/phi3, 1/phi3^2, 1/phi3^3) x 2^32
    uvec3 x = pcg3d(uvec3(pixel, 0u)) + frame * r3;
    return vec3(x >> 8u) * (1.0 / 16777216.0);  // 24 bits: exact in float
}
