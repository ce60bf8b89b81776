// A mesh's pixel as the viewer shades it: the model (filtered_model, srbf_material_eval.glsl) under
// a point light, in the pixel's tangent frame. Shared by the viewer's fragment shader
// (srbf_material.frag) and, through btf-export's standalone text, by the dashboard's WebGL2 preview
// (server/web/preview.js), so that both show the same value for the same scene.
//
//   point_lit_model(uv, lod, position, normal, tangent, eye, light): the model's value at texture
//   coordinates uv and level of detail lod, times the light's intensity light.w over the squared
//   distance to its position light.xyz, seen from eye; world-space position, interpolated normal and
//   tangent (w: the bitangent's handedness, b = cross(n, t) * w, "up the image"). Light or eye below
//   the surface: black, no lobe evaluated.
//   (srgb_encode, for a model of linear values on an 8-bit target, is srgb_encode.glsl's, which the
//   viewer's resolve pass shares; btf-export's text holds both.)
//
// Include after srbf_material_eval.glsl.

vec3 point_lit_model(vec2 uv, float lod, vec3 position, vec3 normal, vec4 tangent, vec3 eye, vec4 light) {
    vec3 n = normalize(normal);
    vec3 t = normalize(tangent.xyz - n * dot(n, tangent.xyz));
    vec3 b = cross(n, t) * tangent.w;
    vec3 to_light = light.xyz - position;
    float d2 = dot(to_light, to_light);
    vec3 l = to_light * inversesqrt(d2);
    vec3 v = normalize(eye - position);
    vec3 wi = vec3(dot(l, t), dot(l, b), dot(l, n));
    vec3 wo = vec3(dot(v, t), dot(v, b), dot(v, n));
    if (wi.z <= 0.0 || wo.z <= 0.0) return vec3(0.0);
    return filtered_model(uv, lod, wi, wo) * (light.w / d2);
}
