// Directions and direction sets.
//
// Directions are unit vectors in the sample's tangent frame: z is the surface normal, the
// hemisphere above the surface is z >= 0. Bonn angles (theta, phi in degrees) map to
// (sin(theta) cos(phi), sin(theta) sin(phi), cos(theta)).
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

namespace btf {

using Vec3 = glm::dvec3;

// Polar angle theta from the normal and azimuth phi, both in degrees.
struct Angles {
    double theta_deg = 0;
    double phi_deg = 0;
};

Vec3 direction_from_angles(Angles angles);
// theta in [0, 180], phi in [0, 360); phi is 0 at the poles.
Angles angles_from_direction(const Vec3& direction);

// How far a direction may be from unit length before a reader rejects it (it is normalised
// when within), and how far below the horizon (z) it may point.
inline constexpr double kUnitLengthTolerance = 1e-3;
inline constexpr double kHorizonTolerance = 1e-6;
// Two directions closer than this (in Euclidean distance) are the same direction.
inline constexpr double kSameDirectionTolerance = 1e-6;

// Checks that v is a unit vector on or above the horizon and returns it normalised; otherwise throws
// btf::Error whose message starts with `where` (for example "manifest.json: sample 12: light").
Vec3 checked_hemisphere_direction(const Vec3& v, const std::string& where);

// An ordered list of distinct unit directions on the upper hemisphere.
class DirectionSet {
public:
    DirectionSet() = default;
    // Validates (unit length, above the horizon, distinct) and normalises; throws btf::Error naming
    // the offending entry, prefixed by `what`.
    static DirectionSet from_vectors(std::vector<Vec3> directions, const std::string& what = "direction");
    static DirectionSet from_angles(std::span<const Angles> angles, const std::string& what = "direction");
    // The Bonn UBO2003 sampling: theta = 0, 15, 30, 45, 60, 75 degrees with 1, 6, 12, 18, 20, 24
    // azimuths equally spaced from phi = 0; theta ascending, then phi ascending (81 directions).
    static DirectionSet bonn81();

    std::size_t size() const { return directions_.size(); }
    bool empty() const { return directions_.empty(); }
    const Vec3& operator[](std::size_t i) const { return directions_[i]; }
    std::span<const Vec3> vectors() const { return directions_; }
    // Index of the direction within kSameDirectionTolerance of v, if any.
    std::optional<std::size_t> find(const Vec3& v) const;

private:
    std::vector<Vec3> directions_;
};

// Reads a direction file: one direction per line, either "x y z" (a unit vector in the tangent
// frame) or "theta phi" (Bonn angles in degrees), the same form on every line; blank lines and text
// after '#' are ignored. Every entry is checked (unit length, not below the horizon, theta in
// [0, 90], no repeats); errors name the file and line. `what` ("light", "view") names the set.
DirectionSet read_direction_file(const std::string& file, const std::string& what);

// The Bonn UBO2003 (theta, phi) list in its canonical order, the angles of DirectionSet::bonn81().
std::vector<Angles> bonn81_angles();

}  // namespace btf
