#version 450
// Texel space: one triangle over the whole target, texture coordinates 0 at the top-left corner and 1
// at the bottom-right, so pixel (x, y) of a W x H target samples texel (x, y) of a W x H level at its
// centre: the flat sample as the dataset's camera saw it. Draw 3 vertices, no vertex buffer.
layout(location = 0) out vec3 world_position;
layout(location = 1) out vec3 world_normal;
layout(location = 2) out vec4 world_tangent;
layout(location = 3) out vec2 texcoord;

void main() {
    vec2 corner = vec2((gl_VertexIndex << 1) & 2, gl_VertexIndex & 2);  // (0,0), (2,0), (0,2)
    world_position = vec3(0.0);
    world_normal = vec3(0.0, 0.0, 1.0);
    world_tangent = vec4(1.0, 0.0, 0.0, 1.0);
    texcoord = corner;
    gl_Position = vec4(corner * 2.0 - 1.0, 0.0, 1.0);  // Vulkan: clip y = -1 is the top row
}
