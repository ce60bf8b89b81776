#version 450
#extension GL_GOOGLE_include_directive : require
// The viewer's meshes: world-space position, normal, tangent (w: the bitangent's sign, so that the
// frame's y is "up the image") and texture coordinates, passed on to the fragment shader.
#include "viewer_frame.glsl"

layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec4 tangent;
layout(location = 3) in vec2 uv;

layout(location = 0) out vec3 world_position;
layout(location = 1) out vec3 world_normal;
layout(location = 2) out vec4 world_tangent;
layout(location = 3) out vec2 texcoord;

void main() {
    world_position = position;
    world_normal = normal;
    world_tangent = tangent;
    texcoord = uv;
    gl_Position = frame.view_proj * vec4(position, 1.0);
}
