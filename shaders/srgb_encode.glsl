// srgb_encode(rgb): clamped to [0, 1] and sRGB-encoded: a model of linear values shown on an 8-bit
// target. Shared by the viewer's material (srbf_material.frag), its resolve pass (viewer_resolve.frag)
// and, through btf-export's standalone text, the dashboard's WebGL2 preview.

vec3 srgb_encode(vec3 linear) {
    vec3 c = clamp(linear, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
