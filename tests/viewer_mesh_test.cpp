// The viewer's meshes (built-in ones and OBJ files), their tangent frames and the camera controls:
// no device needed.
#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <glm/geometric.hpp>

#include "camera.h"
#include "mesh.h"
#include "renderer.h"
#include "test_support.h"

namespace btf::viewer {
namespace {
using ::testing::HasSubstr;

glm::vec3 v3(const std::array<float, 3>& a) { return {a[0], a[1], a[2]}; }
glm::vec3 v3(const std::array<float, 4>& a) { return {a[0], a[1], a[2]}; }

// Unit normals and tangents, orthogonal, handedness +-1, every index valid, within `radius` of the origin.
void expect_valid_frames(const Mesh& mesh, float radius = 1) {
    for (uint32_t i : mesh.indices) ASSERT_LT(i, mesh.vertices.size());
    for (const Vertex& v : mesh.vertices) {
        const glm::vec3 n = v3(v.normal), t = v3(v.tangent);
        EXPECT_NEAR(glm::length(n), 1.0f, 1e-4f) << mesh.name;
        EXPECT_NEAR(glm::length(t), 1.0f, 1e-4f) << mesh.name;
        EXPECT_NEAR(glm::dot(n, t), 0.0f, 1e-4f) << mesh.name;
        EXPECT_EQ(std::abs(v.tangent[3]), 1.0f) << mesh.name;
        EXPECT_LE(glm::length(v3(v.position)), radius + 1e-4f) << mesh.name;
    }
}

TEST(ViewerMesh, BuiltInMeshesHaveTheThesisTriangleCounts) {
    EXPECT_EQ(make_plane().triangle_count(), 800u);
    EXPECT_EQ(make_cloth().triangle_count(), 59168u);
    EXPECT_EQ(make_knot().triangle_count(), 69630u);
    for (auto name : kBuiltinMeshes) expect_valid_frames(load_mesh(name), name == "plane" ? std::sqrt(2.0f) : 1.0f);
}

TEST(ViewerMesh, ThePlaneCarriesTheModelFilesFrame) {
    // x along the image's rows = world +x, y up the image = world -z, normal +y.
    const Mesh plane = make_plane(4);
    for (const Vertex& v : plane.vertices) {
        EXPECT_NEAR(glm::distance(v3(v.normal), glm::vec3(0, 1, 0)), 0.0f, 1e-6f);
        EXPECT_NEAR(glm::distance(v3(v.tangent), glm::vec3(1, 0, 0)), 0.0f, 1e-6f);
        const glm::vec3 up_the_image = glm::cross(v3(v.normal), v3(v.tangent)) * v.tangent[3];
        EXPECT_NEAR(glm::distance(up_the_image, glm::vec3(0, 0, -1)), 0.0f, 1e-6f);
        // The image's top row (v = 0) is at z = -1.
        EXPECT_NEAR(v.uv[1], (v.position[2] + 1) / 2, 1e-6f);
    }
}

TEST(ViewerMesh, ClosedMeshesFaceOutward) {
    // Counter-clockwise seen from outside: a positive signed volume; normals agree with the faces.
    for (const Mesh& mesh : {make_sphere(), make_knot(120, 16)}) {
        double volume = 0;
        for (std::size_t t = 0; t < mesh.indices.size(); t += 3) {
            const Vertex &a = mesh.vertices[mesh.indices[t]], &b = mesh.vertices[mesh.indices[t + 1]],
                         &c = mesh.vertices[mesh.indices[t + 2]];
            volume += double(glm::dot(v3(a.position), glm::cross(v3(b.position), v3(c.position)))) / 6;
            const glm::vec3 face = glm::cross(v3(b.position) - v3(a.position), v3(c.position) - v3(a.position));
            if (glm::length(face) < 1e-9f) continue;  // the sphere's pole triangles
            EXPECT_GT(glm::dot(face, v3(a.normal) + v3(b.normal) + v3(c.normal)), 0.0f) << mesh.name << " triangle " << t / 3;
        }
        EXPECT_GT(volume, 0.0) << mesh.name;
    }
    for (const Vertex& v : make_sphere().vertices) EXPECT_NEAR(glm::dot(v3(v.normal), v3(v.position)), 1.0f, 1e-3f);
}

TEST(ViewerMesh, ReadsObjFilesWithAndWithoutNormalsAndTextureCoordinates) {
    test::TempDir dir;
    // A unit quad in the xy plane facing +z, texture v up (OBJ's convention), with normals.
    test::write_file(dir / "quad.obj", "# quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                       "vn 0 0 1\ng q\nusemtl none\nf 1/1/1 2/2/1 3/3/1 4/4/1\n");
    const Mesh quad = read_obj(dir / "quad.obj");
    EXPECT_EQ(quad.triangle_count(), 2u);
    expect_valid_frames(quad);
    for (const Vertex& v : quad.vertices) {
        EXPECT_NEAR(glm::distance(v3(v.tangent), glm::vec3(1, 0, 0)), 0.0f, 1e-5f);
        // OBJ's v goes up the image; the frame's y is "up the image": +y here.
        EXPECT_NEAR(glm::distance(glm::cross(v3(v.normal), v3(v.tangent)) * v.tangent[3], glm::vec3(0, 1, 0)), 0.0f, 1e-5f);
    }
    // Positions only, negative indices: normals and texture coordinates are made up.
    test::write_file(dir / "bare.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf -4 -2 -3\nf -4 -3 -1\nf -4 -1 -2\nf -3 -2 -1\n");
    const Mesh bare = read_obj(dir / "bare.obj");
    EXPECT_EQ(bare.triangle_count(), 4u);
    expect_valid_frames(bare);

    test::write_file(dir / "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
    EXPECT_THAT(test::error_of([&] { read_obj(dir / "bad.obj"); }), HasSubstr("bad.obj:3: vertex index 3 is out of range"));
    test::write_file(dir / "nan.obj", "v 0 x 0\n");
    EXPECT_THAT(test::error_of([&] { read_obj(dir / "nan.obj"); }), HasSubstr("nan.obj:1: \"x\" is not a finite number"));
    test::write_file(dir / "none.obj", "v 0 0 0\n");
    EXPECT_THAT(test::error_of([&] { read_obj(dir / "none.obj"); }), HasSubstr("no faces"));
    EXPECT_THAT(test::error_of([&] { load_mesh("teapot"); }), HasSubstr("neither a built-in mesh"));
}

TEST(ViewerCamera, OrbitsAndControls) {
    // Straight above the plane the camera sees the image upright: up is "up the image", world -z.
    const Orbit above{0, 270, 2};
    EXPECT_NEAR(glm::distance(orbit_position(above), glm::dvec3(0, 2, 0)), 0.0, 0.02);  // theta clamped to 0.5 degrees
    EXPECT_NEAR(glm::distance(orbit_up(above), glm::dvec3(0, 0, -1)), 0.0, 0.01);
    for (double theta : {10.0, 45.0, 90.0, 150.0})
        for (double phi : {0.0, 100.0, 270.0}) {
            const Orbit o{theta, phi, 3};
            EXPECT_NEAR(glm::dot(glm::normalize(orbit_position(o)), orbit_up(o)), 0.0, 1e-9);
            EXPECT_NEAR(glm::length(orbit_position(o)), 3.0, 1e-9);
        }
    // The tangent-frame direction (theta, phi) of the plane is the orbit direction (theta, phi).
    const Vec3 d = direction_from_angles({30, 60});
    const glm::dvec3 world = glm::normalize(orbit_position({30, 60, 1}));
    EXPECT_NEAR(glm::distance(world, glm::dvec3(d.x, d.z, -d.y)), 0.0, 1e-9);

    Orbit o{45, 270, 3};
    drag_orbit(o, 100, -50);
    EXPECT_NEAR(o.phi_deg, 270 - 100 * kDegreesPerPixel, 1e-9);
    EXPECT_NEAR(o.theta_deg, 45 + 50 * kDegreesPerPixel, 1e-9);
    drag_orbit(o, 0, 10000);
    EXPECT_EQ(o.theta_deg, 1.0);
    zoom(o, 100);
    EXPECT_EQ(o.distance, kMinDistance);
    Orbit light{40, 350, 3};
    move_light(light, 3, 30);
    EXPECT_NEAR(light.phi_deg, 5, 1e-9);
    EXPECT_EQ(light.theta_deg, 179.0);
    SceneSettings s;
    change_exposure(s, 2);
    EXPECT_NEAR(s.exposure, kExposureStep * kExposureStep, 1e-12);
    change_tiling(s, -10);
    EXPECT_EQ(s.tiling, 1.0 / 16);
}

}  // namespace
}  // namespace btf::viewer
