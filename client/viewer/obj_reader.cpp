// read_obj (mesh.h): Wavefront OBJ geometry into a Mesh.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <numbers>
#include <tuple>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "base/error.h"
#include "mesh.h"

namespace btf::viewer {
namespace {

std::string_view next_token(std::string_view& line) {
    const auto start = line.find_first_not_of(" \t\r");
    if (start == std::string_view::npos) {
        line = {};
        return {};
    }
    line.remove_prefix(start);
    const auto end = line.find_first_of(" \t\r");
    const std::string_view token = line.substr(0, end);
    line.remove_prefix(end == std::string_view::npos ? line.size() : end);
    return token;
}

struct ObjReader {
    const std::filesystem::path& file;
    std::size_t line_number = 0;

    [[noreturn]] void bad(const std::string& what) const { fail(file.string(), ":", line_number, ": ", what); }

    float number(std::string_view token) const {
        float value = 0;
        const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
        if (ec != std::errc() || end != token.data() + token.size() || !std::isfinite(value))
            bad(cat("\"", token, "\" is not a finite number"));
        return value;
    }

    // A 1-based (or negative, counted from the end) index into `count` items; -1 for an empty field.
    int64_t index(std::string_view field, std::size_t count, const char* what) const {
        if (field.empty()) return -1;
        int64_t i = 0;
        const auto [end, ec] = std::from_chars(field.data(), field.data() + field.size(), i);
        if (ec != std::errc() || end != field.data() + field.size() || i == 0) bad(cat("bad ", what, " index \"", field, "\""));
        const int64_t resolved = i > 0 ? i - 1 : int64_t(count) + i;
        if (resolved < 0 || resolved >= int64_t(count))
            bad(cat(what, " index ", i, " is out of range (", count, " defined so far)"));
        return resolved;
    }
};

}  // namespace

Mesh read_obj(const std::filesystem::path& file) {
    std::ifstream in(file);
    require(in.good(), "cannot open the mesh file ", file.string());
    ObjReader reader{file};
    std::vector<glm::vec3> positions, normals;
    std::vector<std::array<float, 2>> uvs;
    Mesh mesh;
    mesh.name = file.filename().string();
    std::map<std::tuple<int64_t, int64_t, int64_t>, uint32_t> vertex_of;  // (v, vt, vn) -> vertex
    bool any_normal_missing = false, any_uv_missing = false;
    std::string text;
    while (std::getline(in, text)) {
        ++reader.line_number;
        std::string_view line(text);
        const std::string_view keyword = next_token(line);
        if (keyword == "v" || keyword == "vn") {
            glm::vec3 p;
            for (int k = 0; k < 3; ++k) {
                const auto token = next_token(line);
                if (token.empty()) reader.bad(cat("\"", keyword, "\" needs 3 numbers"));
                p[k] = reader.number(token);
            }
            (keyword == "v" ? positions : normals).push_back(p);
        } else if (keyword == "vt") {
            const auto u = next_token(line), v = next_token(line);
            if (u.empty()) reader.bad("\"vt\" needs at least 1 number");
            uvs.push_back({reader.number(u), 1.0f - (v.empty() ? 0.0f : reader.number(v))});  // top row first
        } else if (keyword == "f") {
            std::vector<uint32_t> polygon;
            for (auto corner = next_token(line); !corner.empty(); corner = next_token(line)) {
                const auto s1 = corner.find('/');
                const auto s2 = s1 == std::string_view::npos ? std::string_view::npos : corner.find('/', s1 + 1);
                const auto field = [&](std::size_t from, std::size_t to) {
                    return from == std::string_view::npos ? std::string_view{} : corner.substr(from, to - from);
                };
                const int64_t v = reader.index(corner.substr(0, s1), positions.size(), "vertex");
                if (v < 0) reader.bad(cat("face corner \"", corner, "\" has no vertex index"));
                const int64_t vt = reader.index(field(s1 == std::string_view::npos ? s1 : s1 + 1, s2), uvs.size(), "texture coordinate");
                const int64_t vn = reader.index(field(s2 == std::string_view::npos ? s2 : s2 + 1, std::string_view::npos),
                                                normals.size(), "normal");
                any_uv_missing |= vt < 0;
                any_normal_missing |= vn < 0;
                const auto key = std::tuple{v, vt, vn};
                auto [it, added] = vertex_of.try_emplace(key, uint32_t(mesh.vertices.size()));
                if (added) {
                    Vertex vertex;
                    const glm::vec3& p = positions[std::size_t(v)];
                    vertex.position = {p.x, p.y, p.z};
                    if (vt >= 0) vertex.uv = uvs[std::size_t(vt)];
                    if (vn >= 0) {
                        const glm::vec3& n = normals[std::size_t(vn)];
                        vertex.normal = {n.x, n.y, n.z};
                    }
                    mesh.vertices.push_back(vertex);
                }
                polygon.push_back(it->second);
            }
            if (polygon.size() < 3) reader.bad("a face needs at least 3 corners");
            for (std::size_t k = 1; k + 1 < polygon.size(); ++k)
                mesh.indices.insert(mesh.indices.end(), {polygon[0], polygon[k], polygon[k + 1]});
        }
        // Everything else (o, g, s, mtllib, usemtl, l, p, comments) carries no geometry we draw.
    }
    require(!mesh.indices.empty(), file.string(), ": the OBJ file has no faces");
    fit_unit_sphere(mesh);
    if (any_normal_missing) compute_normals(mesh);
    for (Vertex& v : mesh.vertices) {
        const glm::vec3 n(v.normal[0], v.normal[1], v.normal[2]);
        const glm::vec3 unit = glm::length(n) > 0 ? glm::normalize(n) : glm::vec3(0, 1, 0);
        v.normal = {unit.x, unit.y, unit.z};
    }
    if (any_uv_missing) {
        // Spherical projection around the centre: u with the longitude, v from the north pole.
        for (Vertex& v : mesh.vertices) {
            const glm::vec3 p(v.position[0], v.position[1], v.position[2]);
            const float r = glm::length(p);
            v.uv = {float(std::atan2(double(p.x), double(p.z)) / (2 * std::numbers::pi) + 0.5),
                    r > 0 ? float(std::acos(double(std::clamp(p.y / r, -1.0f, 1.0f))) / std::numbers::pi) : 0.5f};
        }
    }
    generate_tangents(mesh);
    return mesh;
}

}  // namespace btf::viewer
