// The viewer's per-draw constants (push constants), shared by its vertex and fragment shaders. The
// C++ twin is btf::viewer::FrameConstants (client/viewer/renderer.h): the same layout, 128 bytes,
// Vulkan's guaranteed limit.
layout(push_constant) uniform Frame {
    mat4 view_proj;  // world to clip; for the light's sphere its model matrix is folded in
    vec4 camera;     // xyz: the eye in world space; texel space: wo in the tangent frame
    vec4 light;      // xyz: the point light in world space; texel space: wi; w: the light's intensity
    vec4 settings;   // x: exposure; y: texture-coordinate tiling; z: texel space: the LOD sampled
    vec4 texel_view; // texel space: uv = texcoord * xy + zw (sub-texel offset, magnification)
} frame;
