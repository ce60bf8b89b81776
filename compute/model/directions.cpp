#include "model/directions.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>

#include <glm/geometric.hpp>

#include "base/error.h"
#include "base/parse.h"

namespace btf {
namespace {
constexpr double kDegree = std::numbers::pi / 180.0;
}

Vec3 direction_from_angles(Angles a) {
    const double t = a.theta_deg * kDegree, p = a.phi_deg * kDegree;
    return {std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t)};
}

Angles angles_from_direction(const Vec3& d) {
    const Vec3 n = glm::normalize(d);
    Angles a;
    a.theta_deg = std::acos(std::clamp(n.z, -1.0, 1.0)) / kDegree;
    const double r = std::hypot(n.x, n.y);
    if (r > 1e-12) {
        a.phi_deg = std::atan2(n.y, n.x) / kDegree;
        if (a.phi_deg < 0) a.phi_deg += 360.0;
        if (a.phi_deg >= 360.0) a.phi_deg -= 360.0;
    }
    return a;
}

Vec3 checked_hemisphere_direction(const Vec3& v, const std::string& where) {
    require(std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z), where, ": direction (", v.x, ", ",
            v.y, ", ", v.z, ") is not finite");
    const double length = glm::length(v);
    require(std::abs(length - 1.0) <= kUnitLengthTolerance, where, ": direction (", v.x, ", ", v.y, ", ", v.z,
            ") is not unit length (length ", length, ")");
    const Vec3 n = v / length;
    require(n.z >= -kHorizonTolerance, where, ": direction (", v.x, ", ", v.y, ", ", v.z,
            ") points below the horizon (z < 0)");
    return n;
}

DirectionSet DirectionSet::from_vectors(std::vector<Vec3> directions, const std::string& what) {
    DirectionSet set;
    set.directions_.reserve(directions.size());
    for (std::size_t i = 0; i < directions.size(); ++i) {
        const Vec3 n = checked_hemisphere_direction(directions[i], cat(what, " ", i));
        if (auto j = set.find(n)) fail(what, " ", i, " repeats ", what, " ", *j);
        set.directions_.push_back(n);
    }
    return set;
}

DirectionSet DirectionSet::from_angles(std::span<const Angles> angles, const std::string& what) {
    std::vector<Vec3> v;
    v.reserve(angles.size());
    for (const Angles& a : angles) v.push_back(direction_from_angles(a));
    return from_vectors(std::move(v), what);
}

std::vector<Angles> bonn81_angles() {
    struct Ring {
        double theta;
        int azimuths;
    };
    static constexpr Ring rings[] = {{0, 1}, {15, 6}, {30, 12}, {45, 18}, {60, 20}, {75, 24}};
    std::vector<Angles> out;
    for (const Ring& r : rings)
        for (int k = 0; k < r.azimuths; ++k) out.push_back({r.theta, 360.0 * k / r.azimuths});
    return out;
}

DirectionSet DirectionSet::bonn81() {
    static const DirectionSet set = from_angles(bonn81_angles(), "Bonn direction");
    return set;
}

std::optional<std::size_t> DirectionSet::find(const Vec3& v) const {
    for (std::size_t i = 0; i < directions_.size(); ++i)
        if (glm::length(directions_[i] - v) < kSameDirectionTolerance) return i;
    return std::nullopt;
}

DirectionSet read_direction_file(const std::string& file, const std::string& what) {
    std::ifstream in(file);
    require(in.good(), file, ": cannot open the ", what, " direction file");
    std::vector<Vec3> directions;
    std::vector<std::size_t> lines;  // of each direction, for messages
    std::size_t columns = 0, line_number = 0;
    for (std::string line; std::getline(in, line);) {
        ++line_number;
        const std::string where = cat(file, ":", line_number);
        line = line.substr(0, line.find('#'));
        std::vector<double> numbers;
        std::size_t pos = 0;
        while ((pos = line.find_first_not_of(" \t\r,", pos)) != std::string::npos) {
            const std::size_t end = line.find_first_of(" \t\r,", pos);
            const std::string token = line.substr(pos, end - pos);
            const auto value = parse_number<double>(token);
            require(value.has_value(), where, ": '", token, "' is not a number");
            numbers.push_back(*value);
            pos = end;
        }
        if (numbers.empty()) continue;
        require(numbers.size() == 2 || numbers.size() == 3, where, ": expected 'x y z' (a unit vector) or "
                     "'theta phi' (degrees), got ", numbers.size(), " numbers");
        require(columns == 0 || numbers.size() == columns, where, ": mixes ", numbers.size(),
                     "-number lines with the ", columns, "-number lines above (use one form throughout)");
        columns = numbers.size();
        Vec3 d;
        if (columns == 2) {
            require(numbers[0] >= 0 && numbers[0] <= 90, where, ": theta ", numbers[0],
                         " is outside [0, 90] degrees");
            d = direction_from_angles({numbers[0], numbers[1]});
        } else {
            d = checked_hemisphere_direction({numbers[0], numbers[1], numbers[2]}, where);
        }
        for (std::size_t i = 0; i < directions.size(); ++i)
            require(glm::length(directions[i] - d) >= kSameDirectionTolerance, where,
                         ": repeats the ", what, " direction on line ", lines[i]);
        directions.push_back(d);
        lines.push_back(line_number);
    }
    require(!directions.empty(), file, ": holds no ", what, " directions");
    return DirectionSet::from_vectors(std::move(directions), cat(file, ": ", what));
}

}  // namespace btf
