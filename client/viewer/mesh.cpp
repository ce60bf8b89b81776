#include "mesh.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <unordered_map>

#include <glm/geometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include "base/error.h"

namespace btf::viewer {
namespace {

using glm::dvec3;
using glm::vec3;

constexpr double kPi = std::numbers::pi;

vec3 to_vec3(const std::array<float, 3>& a) { return {a[0], a[1], a[2]}; }
std::array<float, 3> to_array(const vec3& v) { return {v.x, v.y, v.z}; }

// A (nu + 1) x (nv + 1) vertex grid over the parameter square, position(u, v) for u, v in [0, 1],
// texture coordinates (u * u_repeat, v * v_repeat). Winding: (a, c, b), (b, c, d) with c, d the next
// row, whose normal is dP/dv x dP/du: outward for the parameterisations below. Normals and tangents
// are computed from the triangles.
Mesh grid_mesh(std::string name, uint32_t nu, uint32_t nv, const std::function<dvec3(double, double)>& position,
               double u_repeat = 1, double v_repeat = 1) {
    require(nu >= 1 && nv >= 1, "mesh ", name, ": at least one segment each way");
    Mesh mesh;
    mesh.name = std::move(name);
    mesh.vertices.reserve(std::size_t{nu + 1} * (nv + 1));
    for (uint32_t j = 0; j <= nv; ++j)
        for (uint32_t i = 0; i <= nu; ++i) {
            const double u = double(i) / nu, v = double(j) / nv;
            Vertex vertex;
            vertex.position = to_array(vec3(position(u, v)));
            vertex.uv = {float(u * u_repeat), float(v * v_repeat)};
            mesh.vertices.push_back(vertex);
        }
    mesh.indices.reserve(std::size_t{nu} * nv * 6);
    for (uint32_t j = 0; j < nv; ++j)
        for (uint32_t i = 0; i < nu; ++i) {
            const uint32_t a = j * (nu + 1) + i, b = a + 1, c = a + (nu + 1), d = c + 1;
            mesh.indices.insert(mesh.indices.end(), {a, c, b, b, c, d});
        }
    compute_normals(mesh);
    generate_tangents(mesh);
    return mesh;
}

// Key of an exact position, for vertices that share one.
struct PositionHash {
    std::size_t operator()(const std::array<float, 3>& p) const {
        std::size_t h = 0;
        for (float f : p) h = h * 1000003u ^ std::hash<float>{}(f);
        return h;
    }
};

// A unit vector orthogonal to n.
vec3 any_orthogonal(const vec3& n) {
    const vec3 axis = std::abs(n.x) < 0.9f ? vec3(1, 0, 0) : vec3(0, 1, 0);
    return glm::normalize(axis - n * glm::dot(n, axis));
}

}  // namespace

Mesh make_plane(uint32_t segments) {
    return grid_mesh("plane", segments, segments, [](double u, double v) { return dvec3(2 * u - 1, 0, 2 * v - 1); });
}

Mesh make_sphere(uint32_t longitude, uint32_t latitude) {
    return grid_mesh("sphere", longitude, latitude, [](double u, double v) {
        const double phi = 2 * kPi * u, theta = kPi * v;
        return dvec3(std::sin(theta) * std::sin(phi), std::cos(theta), std::sin(theta) * std::cos(phi));
    });
}

Mesh make_cloth(uint32_t segments) {
    // A square sheet over a round table of radius R at height H: flat on the table, then falling
    // steeply in radial folds. s^2 / (s + c) keeps every profile smooth at the table's edge (slope 0
    // there, growing to 1 far out).
    constexpr double R = 0.45, H = 0.3;
    Mesh mesh = grid_mesh("cloth", segments, segments, [](double u, double v) {
        const double x = 2 * u - 1, z = 2 * v - 1;
        const double r = std::hypot(x, z), angle = std::atan2(z, x);
        const double s = std::max(r - R, 0.0);
        const double bend = s * s / (s + 0.12);
        const double radius = r - 0.6 * bend + 0.09 * bend * std::sin(9 * angle);
        const double y = H - 1.5 * s * s / (s + 0.08);
        return r > 0 ? dvec3(radius * x / r, y, radius * z / r) : dvec3(0, y, 0);
    }, 2, 2);
    fit_unit_sphere(mesh);
    return mesh;
}

Mesh make_knot(uint32_t along, uint32_t around) {
    // Centre line of the (2, 3) torus knot, y up; tube of radius 0.45 with a Frenet frame.
    const auto centre = [](double t) {
        const double r = 2 + std::cos(3 * t);
        return dvec3(r * std::cos(2 * t), -std::sin(3 * t), r * std::sin(2 * t));
    };
    Mesh mesh = grid_mesh("knot", along, around, [&](double u, double v) {
        const double t = 2 * kPi * u, a = 2 * kPi * v, h = 1e-4;
        const dvec3 c = centre(t);
        const dvec3 d1 = (centre(t + h) - centre(t - h)) / (2 * h);
        const dvec3 d2 = (centre(t + h) - 2.0 * c + centre(t - h)) / (h * h);
        const dvec3 tangent = glm::normalize(d1);
        const dvec3 binormal = glm::normalize(glm::cross(tangent, d2));
        const dvec3 normal = glm::cross(binormal, tangent);
        return c + 0.45 * (std::cos(a) * normal + std::sin(a) * binormal);
    }, 8, 1);
    fit_unit_sphere(mesh);
    return mesh;
}

Mesh load_mesh(std::string_view name_or_file) {
    if (name_or_file == "plane") return make_plane();
    if (name_or_file == "sphere") return make_sphere();
    if (name_or_file == "cloth") return make_cloth();
    if (name_or_file == "knot") return make_knot();
    const std::filesystem::path file(name_or_file);
    require(std::filesystem::is_regular_file(file), "mesh \"", name_or_file,
            "\" is neither a built-in mesh (plane, sphere, cloth, knot) nor an OBJ file");
    return read_obj(file);
}

void compute_normals(Mesh& mesh) {
    std::unordered_map<std::array<float, 3>, vec3, PositionHash> by_position;
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        const vec3 p0 = to_vec3(mesh.vertices[mesh.indices[t]].position);
        const vec3 p1 = to_vec3(mesh.vertices[mesh.indices[t + 1]].position);
        const vec3 p2 = to_vec3(mesh.vertices[mesh.indices[t + 2]].position);
        const vec3 area_normal = glm::cross(p1 - p0, p2 - p0);  // length: twice the area
        for (std::size_t k = 0; k < 3; ++k) by_position[mesh.vertices[mesh.indices[t + k]].position] += area_normal;
    }
    for (Vertex& v : mesh.vertices) {
        const auto it = by_position.find(v.position);
        const vec3 n = it == by_position.end() ? vec3(0) : it->second;
        v.normal = to_array(glm::length(n) > 0 ? glm::normalize(n) : vec3(0, 1, 0));
    }
}

void generate_tangents(Mesh& mesh) {
    std::vector<vec3> du(mesh.vertices.size(), vec3(0)), dv(mesh.vertices.size(), vec3(0));
    for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
        const uint32_t i0 = mesh.indices[t], i1 = mesh.indices[t + 1], i2 = mesh.indices[t + 2];
        const Vertex &v0 = mesh.vertices[i0], &v1 = mesh.vertices[i1], &v2 = mesh.vertices[i2];
        const vec3 e1 = to_vec3(v1.position) - to_vec3(v0.position), e2 = to_vec3(v2.position) - to_vec3(v0.position);
        const float du1 = v1.uv[0] - v0.uv[0], dv1 = v1.uv[1] - v0.uv[1];
        const float du2 = v2.uv[0] - v0.uv[0], dv2 = v2.uv[1] - v0.uv[1];
        const float det = du1 * dv2 - du2 * dv1;
        if (std::abs(det) < 1e-12f) continue;  // no texture-space extent: says nothing about the frame
        // dP/du and dP/dv of the triangle, weighted by its area in texture space (|det| / 2).
        const float sign = det > 0 ? 1.0f : -1.0f;
        const vec3 pu = (e1 * dv2 - e2 * dv1) * sign, pv = (e2 * du1 - e1 * du2) * sign;
        for (uint32_t i : {i0, i1, i2}) du[i] += pu, dv[i] += pv;
    }
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        Vertex& v = mesh.vertices[i];
        const vec3 n = to_vec3(v.normal);
        vec3 t = du[i] - n * glm::dot(n, du[i]);
        t = glm::length(t) > 1e-12f ? glm::normalize(t) : any_orthogonal(n);
        const float w = glm::dot(glm::cross(n, t), -dv[i]) >= 0 ? 1.0f : -1.0f;
        v.tangent = {t.x, t.y, t.z, w};
    }
}

void fit_unit_sphere(Mesh& mesh) {
    if (mesh.vertices.empty()) return;
    vec3 lo(INFINITY), hi(-INFINITY);
    for (const Vertex& v : mesh.vertices) lo = glm::min(lo, to_vec3(v.position)), hi = glm::max(hi, to_vec3(v.position));
    const vec3 centre = (lo + hi) * 0.5f;
    float radius = 0;
    for (const Vertex& v : mesh.vertices) radius = std::max(radius, glm::length(to_vec3(v.position) - centre));
    const float scale = radius > 0 ? 1.0f / radius : 1.0f;
    for (Vertex& v : mesh.vertices) v.position = to_array((to_vec3(v.position) - centre) * scale);
}

}  // namespace btf::viewer
