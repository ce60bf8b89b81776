#include "synth/synth.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <exception>
#include <fstream>
#include <mutex>
#include <numbers>
#include <thread>
#include <unistd.h>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "base/durable_file.h"
#include "base/error.h"
#include "data/bonn_layout.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

// The fields are sampled kGridScale times per texel along each axis (even, so that texel centres
// fall on samples); the height march steps at most one sample spacing horizontally.
constexpr uint32_t kGridScale = 2;
constexpr double kMaxStep = 1.0 / kGridScale;
// Bounds the work per ray. Only rays within a few degrees of the horizon need more steps: a view ray
// then takes longer steps, a light ray that has not left the height field by then counts as blocked.
constexpr uint32_t kMaxSteps = 1024;
constexpr uint32_t kMaxSide = 4096;
// Angular radius of the light (its sine): shadows get penumbrae instead of staircase edges.
const double kLightRadius = std::sin(1.5 * std::numbers::pi / 180.0);
// Directions this close to the horizon see or light nothing.
constexpr double kMinCosine = 1e-6;
constexpr double kPi = std::numbers::pi;

// ---- Deterministic noise: everything random is a hash of (seed, stream, lattice point). ----

uint64_t mix64(uint64_t z) {  // the splitmix64 finaliser
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

int64_t wrap(int64_t i, int64_t n) {
    const int64_t r = i % n;
    return r < 0 ? r + n : r;
}

double smoothstep(double edge0, double edge1, double x) {
    const double t = std::clamp((x - edge0) / (edge1 - edge0), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

double fraction(double x) { return x - std::floor(x); }

class Noise {
public:
    Noise(uint64_t seed, uint64_t stream) : key_(mix64(seed ^ mix64(stream))) {}

    // Uniform in [0, 1) for a lattice point, from the top 53 bits of its hash.
    double lattice(int64_t i, int64_t j) const {
        const uint64_t h = mix64(key_ ^ mix64(static_cast<uint64_t>(i) ^ mix64(static_cast<uint64_t>(j) + 0x632be59bd9b4e019ULL)));
        return static_cast<double>(h >> 11) * 0x1.0p-53;
    }

    // Value noise in [0, 1), periodic with (period_u, period_v) lattice cells; u, v in cells.
    double value(double u, double v, int64_t period_u, int64_t period_v) const {
        const double fu = std::floor(u), fv = std::floor(v);
        const auto i = static_cast<int64_t>(fu), j = static_cast<int64_t>(fv);
        const double a = fade(u - fu), b = fade(v - fv);
        const int64_t i0 = wrap(i, period_u), i1 = wrap(i + 1, period_u);
        const int64_t j0 = wrap(j, period_v), j1 = wrap(j + 1, period_v);
        const double bottom = std::lerp(lattice(i0, j0), lattice(i1, j0), a);
        const double top = std::lerp(lattice(i0, j1), lattice(i1, j1), a);
        return std::lerp(bottom, top, b);
    }

private:
    static double fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }
    uint64_t key_;
};

// What a preset sees: the tile's size and seed, and noise that tiles with it.
struct Context {
    uint32_t width = 0, height = 0;
    uint64_t seed = 0;

    // Whole repetitions of a feature of about `period` texels across `side` texels, so the tile wraps.
    static uint32_t count(uint32_t side, double period) {
        return static_cast<uint32_t>(std::max(1.0, std::round(side / period)));
    }
    // Fractal value noise in [0, 1) with features of about (size_u, size_v) texels, `octaves` octaves
    // halving in size; periodic over the tile.
    double fbm(uint64_t stream, double u, double v, double size_u, double size_v, int octaves) const {
        const Noise noise(seed, stream);
        auto cells_u = static_cast<int64_t>(count(width, size_u)), cells_v = static_cast<int64_t>(count(height, size_v));
        double sum = 0, weight = 1, total = 0;
        for (int o = 0; o < octaves; ++o) {
            sum += weight * noise.value(u * static_cast<double>(cells_u) / width, v * static_cast<double>(cells_v) / height,
                                        cells_u, cells_v);
            total += weight;
            weight *= 0.5;
            cells_u *= 2;
            cells_v *= 2;
        }
        return sum / total;
    }
    // Uniform in [0, 1) for an integer key (a thread, a wale, a bump).
    double hash(uint64_t stream, int64_t i, int64_t j = 0) const { return Noise(seed, stream).lattice(i, j); }
};

// What a preset defines at one point of the tile.
struct Fields {
    double height = 0;  // texels
    Vec3 albedo{0.5, 0.5, 0.5};
    double tangent = 0;   // angle of the tangent from the x axis, radians (a line: a and a + pi are the same)
    double specular = 1;  // scales the specular lobe
};

struct Lobe {
    double alpha_tangent = 0.3;    // GGX roughness along the tangent (threads, brushing)
    double alpha_bitangent = 0.3;  // and across it
    Vec3 f0{0.04, 0.04, 0.04};     // Fresnel reflectance at normal incidence
    double exposure = 1.0;         // scales every value: a white Lambertian under normal light gives this
};

struct Preset {
    std::string name;
    std::string summary;
    Lobe lobe;
    Fields (*fields)(const Context&, double u, double v);
};

Vec3 rgb(double r, double g, double b) { return {r, g, b}; }

// Parallel ridges (wales) along y with steep narrow grooves; the pile on the ridges in one colour,
// the backing in the grooves in a darker one, fibre noise streaked along the wales.
Fields corduroy(const Context& c, double u, double v) {
    const double period = static_cast<double>(c.width) / Context::count(c.width, 8.0);
    const double f = fraction(u / period);
    const auto wale = static_cast<int64_t>(std::floor(u / period));
    const double ridge = std::pow(std::sin(kPi * f), 0.6);
    const double pile = c.fbm(1, u, v, 2.0, 6.0, 2);
    Fields out;
    out.height = 2.2 * (ridge + 0.12 * (pile - 0.5));
    const double tone = 0.94 + 0.12 * c.hash(2, wale);
    const Vec3 pile_colour = rgb(0.58, 0.32, 0.15), backing = rgb(0.16, 0.10, 0.07);
    out.albedo = glm::mix(backing, pile_colour, smoothstep(0.2, 0.7, ridge)) * (tone * (0.85 + 0.3 * pile));
    out.tangent = kPi / 2 + 0.3 * (c.fbm(3, u, v, 4.0, 4.0, 2) - 0.5);
    out.specular = ridge;
    return out;
}

// A plain weave: warp threads along y in one colour, weft threads along x in another, each passing
// over and under the other in turn, with the diagonal ripples of twisted yarn and a dark backing
// showing through the gaps.
Fields weave(const Context& c, double u, double v) {
    // Two threads per weave period, so the over-under pattern wraps.
    const double sx = static_cast<double>(c.width) / (2 * Context::count(c.width, 12.0));
    const double sy = static_cast<double>(c.height) / (2 * Context::count(c.height, 12.0));
    const double half_width = 0.42;  // of the thread spacing
    const double radius = 0.35 * std::min(sx, sy), lift = 0.3 * std::min(sx, sy);
    const auto warp = static_cast<int64_t>(std::floor(u / sx)), weft = static_cast<int64_t>(std::floor(v / sy));
    const double dx = u / sx - static_cast<double>(warp) - 0.5, dy = v / sy - static_cast<double>(weft) - 0.5;

    struct Thread {
        double height = -1e30;
        double cross = 0;  // 1 on the thread's crest, 0 at its edges
    };
    // One thread at offset `across` (in spacings) from its centre line, `along` texels along it,
    // `phase` 0 when it is up over the crossing threads of even index.
    auto yarn = [&](double across, double along, double spacing, int64_t phase, double twist_cycles, double length) {
        Thread t;
        if (std::abs(across) >= half_width) return t;
        t.cross = std::sqrt(1.0 - (across / half_width) * (across / half_width));
        const double undulation = 0.5 + 0.5 * std::cos(kPi * (along / spacing - 0.5 - static_cast<double>(phase)));
        const double twist = std::sin(2 * kPi * (twist_cycles * along / length + 0.6 * across));
        t.height = lift * undulation + radius * t.cross * (1.0 + 0.08 * twist);
        return t;
    };
    const double twist_x = Context::count(c.height, 0.6 * sy), twist_y = Context::count(c.width, 0.6 * sx);
    const Thread warp_thread = yarn(dx, v, sy, warp, twist_x, c.height);
    const Thread weft_thread = yarn(dy, u, sx, weft + 1, twist_y, c.width);

    Fields out;
    const bool warp_on_top = warp_thread.height >= weft_thread.height;
    const Thread& top = warp_on_top ? warp_thread : weft_thread;
    if (top.height < 0) {  // a gap: the backing
        out.height = 0;
        out.albedo = rgb(0.05, 0.05, 0.06);
        out.specular = 0;
        return out;
    }
    out.height = top.height;
    const double fibre = warp_on_top ? c.fbm(10, u, v, 1.0, 3.0, 2) : c.fbm(11, u, v, 3.0, 1.0, 2);
    const double tone = 0.92 + 0.16 * (warp_on_top ? c.hash(12, warp) : c.hash(13, weft));
    const Vec3 colour = warp_on_top ? rgb(0.74, 0.64, 0.46) : rgb(0.18, 0.27, 0.55);
    out.albedo = colour * (tone * (0.9 + 0.2 * fibre) * (0.7 + 0.3 * top.cross));
    // The fibres of twisted yarn lie at an angle to the thread.
    out.tangent = warp_on_top ? kPi / 2 - 0.35 : 0.35;
    out.specular = 0.6;
    return out;
}

// Random round bumps of varied size on a jittered grid, an albedo of two colours mixed by noise,
// speckle, a tint per bump and dirt in the hollows.
Fields bumps(const Context& c, double u, double v) {
    const uint32_t nx = Context::count(c.width, 10.0), ny = Context::count(c.height, 10.0);
    const double cx = static_cast<double>(c.width) / nx, cy = static_cast<double>(c.height) / ny;
    const double cell = std::min(cx, cy);
    const auto ci = static_cast<int64_t>(std::floor(u / cx)), cj = static_cast<int64_t>(std::floor(v / cy));
    double height = 0, strongest = 0, tint = 0.5;
    // A bump stays within 0.8 cells of its centre, which lies inside its cell: neighbours suffice.
    for (int64_t dj = -1; dj <= 1; ++dj)
        for (int64_t di = -1; di <= 1; ++di) {
            const int64_t i = ci + di, j = cj + dj;
            const int64_t wi = wrap(i, nx), wj = wrap(j, ny);
            const double centre_u = (static_cast<double>(i) + 0.2 + 0.6 * c.hash(20, wi, wj)) * cx;
            const double centre_v = (static_cast<double>(j) + 0.2 + 0.6 * c.hash(21, wi, wj)) * cy;
            const double radius = (0.45 + 0.35 * c.hash(22, wi, wj)) * cell;
            const double peak = (0.5 + 0.5 * c.hash(23, wi, wj)) * 0.3 * cell;
            const double d2 = ((u - centre_u) * (u - centre_u) + (v - centre_v) * (v - centre_v)) / (radius * radius);
            if (d2 >= 1) continue;
            const double b = peak * (1 - d2) * (1 - d2);
            height += b;
            if (b > strongest) {
                strongest = b;
                tint = c.hash(24, wi, wj);
            }
        }
    Fields out;
    out.height = height + 0.15 * (c.fbm(25, u, v, 3.0, 3.0, 2) - 0.5);
    const double mix = smoothstep(0.35, 0.65, c.fbm(26, u, v, 12.0, 12.0, 4));
    const double speckle = c.fbm(27, u, v, 1.5, 1.5, 2);
    const double dirt = 0.55 + 0.45 * smoothstep(0.0, 0.15 * cell, height);
    out.albedo = glm::mix(rgb(0.52, 0.48, 0.40), rgb(0.36, 0.22, 0.14), mix) *
                 ((0.9 + 0.2 * tint) * (0.9 + 0.2 * speckle) * dirt);
    out.tangent = kPi * c.fbm(28, u, v, 8.0, 8.0, 2);
    out.specular = 0.8;
    return out;
}

// Nearly flat metal: gentle dents and fine streaks along the brushing (x), which also make its
// reflectance vary a little.
Fields brushed_metal(const Context& c, double u, double v) {
    const double streak = c.fbm(30, u, v, 24.0, 2.0, 2);
    Fields out;
    out.height = 0.25 * c.fbm(31, u, v, 20.0, 20.0, 3) + 0.04 * streak;
    out.albedo = rgb(0.40, 0.40, 0.43) * (0.8 + 0.4 * streak);
    out.tangent = 0.1 * (c.fbm(32, u, v, 16.0, 16.0, 2) - 0.5);
    out.specular = 0.85 + 0.15 * streak;
    return out;
}

const std::vector<Preset>& presets() {
    static const std::vector<Preset> list = {
        {"corduroy", "parallel ridges along y: pile in one colour, backing in the grooves in another",
         {0.3, 0.6, rgb(0.04, 0.04, 0.04), 1.3}, corduroy},
        {"weave", "plain over-under weave: warp threads (beige) along y, weft threads (blue) along x",
         {0.2, 0.5, rgb(0.04, 0.04, 0.04), 1.2}, weave},
        {"bumps", "random bumps with noisy albedo and dirt in the hollows, glossy",
         {0.25, 0.35, rgb(0.04, 0.04, 0.04), 1.15}, bumps},
        {"brushed-metal", "nearly flat metal brushed along x: strongly anisotropic highlight",
         {0.1, 0.45, rgb(0.91, 0.92, 0.92), 0.15}, brushed_metal},
    };
    return list;
}

std::string preset_names() {
    std::string names;
    for (const Preset& p : presets()) names += (names.empty() ? "" : ", ") + p.name;
    return names;
}

const Preset& find_preset(const std::string& name) {
    for (const Preset& p : presets())
        if (p.name == name) return p;
    fail("unknown synthetic preset '", name, "' (valid: ", preset_names(), ")");
}

void check_texel(uint32_t x, uint32_t y, uint32_t width, uint32_t height) {
    require(x < width && y < height, "texel (", x, ", ", y, ") is outside the ", width, "x", height, " synthetic material");
}

unsigned thread_count(unsigned requested) {
    return requested != 0 ? requested : std::max(1u, std::thread::hardware_concurrency());
}

// The shading fields of one grid point.
struct Shading {
    float nx, ny, nz, r, g, b;
    float tangent_c, tangent_s;  // (cos 2a, sin 2a) of the tangent angle a: a line field interpolates
                                 // this way without the sign flips of a vector field
    float specular;
};

// The point a texel shows for one view, with what shading needs. Floats: this is cached for a whole
// image per view, and evaluate() goes through it too so that it agrees with render() exactly.
struct Visible {
    float px, py, pz;
    float nx, ny, nz;  // unit normal
    float tx, ty, tz;  // unit tangent, perpendicular to the normal
    float r, g, b, specular;
    bool valid;  // false when the view is at or below the horizon
};

}  // namespace

struct SynthMaterial::Impl {
    SynthOptions options;
    Lobe lobe;
    uint32_t grid_width = 0, grid_height = 0;
    std::vector<float> heights;  // relative to the reference plane (the mean height)
    std::vector<Shading> shading;
    double height_min = 0, height_max = 0;

    std::size_t index(int64_t i, int64_t j) const {
        return static_cast<std::size_t>(wrap(j, grid_height)) * grid_width + static_cast<std::size_t>(wrap(i, grid_width));
    }

    // Bilinear interpolation weights and corners at a position in texels, periodic.
    struct Corners {
        std::size_t i00, i10, i01, i11;
        double a, b;
    };
    Corners corners(double u, double v) const {
        const double gu = u * kGridScale, gv = v * kGridScale;
        const double fu = std::floor(gu), fv = std::floor(gv);
        // One wrap per axis (a division, so the hot path avoids it when already inside the tile).
        auto wrapped = [](double f, uint32_t n) {
            const auto i = static_cast<int64_t>(f);
            return static_cast<std::size_t>(i >= 0 && i < int64_t{n} ? i : wrap(i, n));
        };
        const std::size_t i0 = wrapped(fu, grid_width), j0 = wrapped(fv, grid_height);
        const std::size_t i1 = i0 + 1 == grid_width ? 0 : i0 + 1, j1 = j0 + 1 == grid_height ? 0 : j0 + 1;
        const std::size_t row0 = j0 * grid_width, row1 = j1 * grid_width;
        return {row0 + i0, row0 + i1, row1 + i0, row1 + i1, gu - fu, gv - fv};
    }

    double height_at(double u, double v) const {
        const Corners k = corners(u, v);
        const double bottom = std::lerp(double{heights[k.i00]}, double{heights[k.i10]}, k.a);
        const double top = std::lerp(double{heights[k.i01]}, double{heights[k.i11]}, k.a);
        return std::lerp(bottom, top, k.b);
    }

    // The point of the surface texel (x, y) shows: its camera ray, through (x + 0.5, y + 0.5) on the
    // reference plane, is marched down from the top of the height field to the first crossing, which
    // is then refined by regula falsi.
    Visible visible(uint32_t x, uint32_t y, const Vec3& view) const {
        Visible out{};
        if (view.z < kMinCosine) return out;
        const Vec3 origin(x + 0.5, y + 0.5, 0.0);
        // Above the surface everywhere for t >= t_top, below it for t <= t_bottom.
        const double t_top = height_max / view.z, t_bottom = height_min / view.z;
        const double horizontal = std::hypot(view.x, view.y);
        const double steps = std::clamp(std::ceil((t_top - t_bottom) * horizontal / kMaxStep), 1.0, double{kMaxSteps});
        const double dt = (t_top - t_bottom) / steps;
        auto gap = [&](double t) {  // height of the ray above the surface
            const Vec3 p = origin + t * view;
            return p.z - height_at(p.x, p.y);
        };
        double t_above = t_top, gap_above = gap(t_top), t_below = t_bottom, gap_below = 0;
        for (uint32_t k = 1; k <= static_cast<uint32_t>(steps); ++k) {
            const double t = k == static_cast<uint32_t>(steps) ? t_bottom : t_top - k * dt;
            const double g = gap(t);
            if (g <= 0) {
                t_below = t;
                gap_below = g;
                break;
            }
            t_above = t;
            gap_above = g;
        }
        double t_hit = t_below;
        for (int iteration = 0; iteration < 4 && gap_above - gap_below > 0; ++iteration) {
            t_hit = t_above + (t_below - t_above) * gap_above / (gap_above - gap_below);
            const double g = gap(t_hit);
            if (g > 0) {
                t_above = t_hit;
                gap_above = g;
            } else {
                t_below = t_hit;
                gap_below = g;
            }
        }
        const Vec3 p = origin + t_hit * view;

        const Corners k = corners(p.x, p.y);
        const Shading& s00 = shading[k.i00];
        const Shading& s10 = shading[k.i10];
        const Shading& s01 = shading[k.i01];
        const Shading& s11 = shading[k.i11];
        auto mix = [&](float Shading::*field) {
            const double bottom = std::lerp(double{s00.*field}, double{s10.*field}, k.a);
            const double top = std::lerp(double{s01.*field}, double{s11.*field}, k.a);
            return std::lerp(bottom, top, k.b);
        };
        const Vec3 normal = glm::normalize(Vec3(mix(&Shading::nx), mix(&Shading::ny), mix(&Shading::nz)));
        const double angle = 0.5 * std::atan2(mix(&Shading::tangent_s), mix(&Shading::tangent_c));
        Vec3 tangent(std::cos(angle), std::sin(angle), 0.0);
        tangent -= normal * glm::dot(normal, tangent);
        // Only where the normal lies along the tangent (a vertical wall across it): any tangent will do.
        tangent = glm::length(tangent) > 1e-6 ? glm::normalize(tangent) : glm::normalize(glm::cross(normal, Vec3(0, 0, 1)));
        const auto f = [](double value) { return static_cast<float>(value); };
        out = {f(p.x),      f(p.y),      f(p.z),          f(normal.x),           f(normal.y),
               f(normal.z), f(tangent.x), f(tangent.y),   f(tangent.z),          f(mix(&Shading::r)),
               f(mix(&Shading::g)), f(mix(&Shading::b)), f(mix(&Shading::specular)), true};
        return out;
    }

    // The fraction of the light's disc that `p` sees: the ray toward the light is marched until it
    // leaves the height field; at each step, the angle between the light and the top of the surface
    // below the ray (as seen from p) is compared with the light's radius.
    double light_visibility(const Vec3& p, const Vec3& light) const {
        const double horizontal = std::hypot(light.x, light.y);
        const double rise = height_max - p.z;
        if (horizontal < 1e-9 || rise <= 0) return 1.0;  // nothing of a height field lies straight above p
        const double s_exit = rise / light.z;
        const double needed = std::ceil(s_exit * horizontal / kMaxStep);
        const bool truncated = needed > kMaxSteps;
        const double steps = std::clamp(needed, 1.0, double{kMaxSteps});
        const double ds = truncated ? kMaxStep / horizontal : s_exit / steps;
        double visibility = 1.0;
        for (uint32_t k = 1; k <= static_cast<uint32_t>(steps); ++k) {
            const double s = k * ds;
            const Vec3 q = p + s * light;
            const double gap = q.z - height_at(q.x, q.y);
            if (gap * horizontal >= kLightRadius * s) continue;  // cheap test: clear by more than the radius
            // Sine of the angle between the light and the surface point below q, seen from p.
            const double r = s * horizontal, rise_to_surface = s * light.z - gap;
            const double clearance = gap * horizontal / std::sqrt(r * r + rise_to_surface * rise_to_surface);
            visibility = std::min(visibility, smoothstep(-kLightRadius, kLightRadius, clearance));
            if (visibility <= 0) return 0.0;
        }
        return truncated ? 0.0 : visibility;
    }

    Vec3 shade(const Visible& point, const Vec3& light, const Vec3& view) const {
        if (!point.valid || light.z < kMinCosine) return Vec3(0.0);
        const Vec3 n(point.nx, point.ny, point.nz);
        const double cos_i = glm::dot(n, light);
        if (cos_i <= 0) return Vec3(0.0);
        // Lifted a little, so that the interpolated surface does not shadow the point it passes through.
        const double visibility = light_visibility(Vec3(point.px, point.py, double{point.pz} + 1e-3), light);
        if (visibility <= 0) return Vec3(0.0);
        const Vec3 albedo(point.r, point.g, point.b);
        Vec3 value = albedo * cos_i;  // pi * (albedo / pi) * cos

        if (point.specular > 0) {
            // Anisotropic GGX with height-correlated Smith masking-shadowing and Schlick Fresnel.
            // Radiance is pi * f * cos_i; with f = D G F / (4 cos_i cos_o) the cos_i cancels.
            const Vec3 t(point.tx, point.ty, point.tz);
            const Vec3 b = glm::cross(n, t);
            const double at = lobe.alpha_tangent, ab = lobe.alpha_bitangent;
            // The point was found visible, so only interpolation can tilt its normal away from the view.
            const double cos_o = std::max(glm::dot(n, view), 1e-4);
            const Vec3 h = glm::normalize(light + view);
            const double hn = glm::dot(h, n);
            if (hn > 0) {
                const double ht = glm::dot(h, t) / at, hb = glm::dot(h, b) / ab;
                const double denominator = ht * ht + hb * hb + hn * hn;
                const double D = 1.0 / (kPi * at * ab * denominator * denominator);
                auto lambda = [&](const Vec3& w, double cos_w) {
                    const double wt = glm::dot(w, t) * at, wb = glm::dot(w, b) * ab;
                    return 0.5 * (std::sqrt(1.0 + (wt * wt + wb * wb) / (cos_w * cos_w)) - 1.0);
                };
                const double G = 1.0 / (1.0 + lambda(light, cos_i) + lambda(view, cos_o));
                const double m = 1.0 - std::clamp(glm::dot(light, h), 0.0, 1.0), schlick = m * m * m * m * m;
                const Vec3 F = lobe.f0 + (Vec3(1.0) - lobe.f0) * schlick;
                value += F * (kPi * double{point.specular} * D * G / (4.0 * cos_o));
            }
        }
        return value * (lobe.exposure * visibility);
    }

    // Image rows are stored top row first, while the tangent frame's y points up the image: row y
    // is the surface's grid row height - 1 - y.
    uint32_t surface_row(uint32_t image_row) const { return options.height - 1 - image_row; }

    void render_row(uint32_t y, const Vec3& light, const Vec3& view, Image& image) const {
        for (uint32_t x = 0; x < options.width; ++x) {
            const Vec3 v = shade(visible(x, surface_row(y), view), light, view);
            for (uint32_t c = 0; c < 3; ++c) image.at(x, y, c) = static_cast<float>(v[static_cast<int>(c)]);
        }
    }
};

std::vector<std::string> synth_presets() {
    std::vector<std::string> names;
    for (const Preset& p : presets()) names.push_back(p.name);
    return names;
}

std::string synth_preset_summary(const std::string& name) { return find_preset(name).summary; }

SynthMaterial::SynthMaterial(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

const SynthOptions& SynthMaterial::options() const { return impl_->options; }

SynthMaterial SynthMaterial::create(const SynthOptions& options) {
    const Preset& preset = find_preset(options.preset);
    require(options.width > 0 && options.height > 0, "synthetic material size ", options.width, "x", options.height,
            " is empty (width and height must be at least 1)");
    require(options.width <= kMaxSide && options.height <= kMaxSide, "synthetic material size ", options.width, "x",
            options.height, " is too large (at most ", kMaxSide, " texels a side)");

    auto impl = std::make_shared<Impl>();
    impl->options = options;
    impl->lobe = preset.lobe;
    const uint32_t gw = options.width * kGridScale, gh = options.height * kGridScale;
    impl->grid_width = gw;
    impl->grid_height = gh;
    const std::size_t count = std::size_t{gw} * gh;
    impl->heights.resize(count);
    impl->shading.resize(count);

    const Context context{options.width, options.height, options.seed};
    std::vector<Fields> fields(count);
    double sum = 0;
    for (uint32_t j = 0; j < gh; ++j)
        for (uint32_t i = 0; i < gw; ++i) {
            Fields& f = fields[std::size_t{j} * gw + i];
            f = preset.fields(context, static_cast<double>(i) / kGridScale, static_cast<double>(j) / kGridScale);
            require(std::isfinite(f.height), "synthetic preset ", preset.name, " gave a non-finite height");
            sum += f.height;
        }
    const double mean = sum / static_cast<double>(count);
    impl->height_min = 1e300;
    impl->height_max = -1e300;
    for (std::size_t k = 0; k < count; ++k) {
        impl->heights[k] = static_cast<float>(fields[k].height - mean);
        const double h = impl->heights[k];  // the bounds of what is stored, which the marches rely on
        impl->height_min = std::min(impl->height_min, h);
        impl->height_max = std::max(impl->height_max, h);
    }
    // Normals from central differences of the (periodic) height field.
    for (uint32_t j = 0; j < gh; ++j)
        for (uint32_t i = 0; i < gw; ++i) {
            const auto si = static_cast<int64_t>(i), sj = static_cast<int64_t>(j);
            const double du = (double{impl->heights[impl->index(si + 1, sj)]} - double{impl->heights[impl->index(si - 1, sj)]}) *
                              (kGridScale / 2.0);
            const double dv = (double{impl->heights[impl->index(si, sj + 1)]} - double{impl->heights[impl->index(si, sj - 1)]}) *
                              (kGridScale / 2.0);
            const Vec3 n = glm::normalize(Vec3(-du, -dv, 1.0));
            const Fields& f = fields[std::size_t{j} * gw + i];
            const auto c = [](double value) { return static_cast<float>(value); };
            impl->shading[std::size_t{j} * gw + i] = {c(n.x), c(n.y), c(n.z), c(f.albedo.x), c(f.albedo.y), c(f.albedo.z),
                                                      c(std::cos(2 * f.tangent)), c(std::sin(2 * f.tangent)), c(f.specular)};
        }
    return SynthMaterial(std::move(impl));
}

SynthSurface SynthMaterial::surface(uint32_t x, uint32_t y) const {
    check_texel(x, y, width(), height());
    const std::size_t k = impl_->index(int64_t{x} * kGridScale + kGridScale / 2, int64_t{impl_->surface_row(y)} * kGridScale + kGridScale / 2);
    const Shading& s = impl_->shading[k];
    return {double{impl_->heights[k]}, Vec3(s.nx, s.ny, s.nz), Vec3(s.r, s.g, s.b)};
}

Vec3 SynthMaterial::evaluate(uint32_t x, uint32_t y, const Vec3& light, const Vec3& view) const {
    check_texel(x, y, width(), height());
    const Vec3 l = glm::normalize(light), v = glm::normalize(view);
    return impl_->shade(impl_->visible(x, impl_->surface_row(y), v), l, v);
}

Image SynthMaterial::render(const Vec3& light, const Vec3& view, unsigned threads) const {
    const Vec3 l = glm::normalize(light), v = glm::normalize(view);
    Image image(width(), height(), 3);
    const unsigned n = std::min(thread_count(threads), height());
    // Rows are interleaved over the threads, so expensive regions are shared out.
    auto work = [&](unsigned first) {
        for (uint32_t y = first; y < height(); y += n) impl_->render_row(y, l, v, image);
    };
    if (n <= 1) {
        work(0);
        return image;
    }
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < n; ++t) pool.emplace_back(work, t);
    for (std::thread& t : pool) t.join();
    return image;
}

void SynthMaterial::render_view(const Vec3& view, std::span<const Vec3> lights,
                                const std::function<void(std::size_t, const Image&)>& sink) const {
    const Vec3 v = glm::normalize(view);
    std::vector<Visible> points(std::size_t{width()} * height());
    for (uint32_t y = 0; y < height(); ++y)
        for (uint32_t x = 0; x < width(); ++x) points[std::size_t{y} * width() + x] = impl_->visible(x, impl_->surface_row(y), v);
    Image image(width(), height(), 3);
    for (std::size_t li = 0; li < lights.size(); ++li) {
        const Vec3 l = glm::normalize(lights[li]);
        for (uint32_t y = 0; y < height(); ++y)
            for (uint32_t x = 0; x < width(); ++x) {
                const Vec3 value = impl_->shade(points[std::size_t{y} * width() + x], l, v);
                for (uint32_t c = 0; c < 3; ++c) image.at(x, y, c) = static_cast<float>(value[static_cast<int>(c)]);
            }
        sink(li, image);
    }
}

// ---- Formats and the Bonn writer ----

namespace {
struct FormatName {
    PixelFormat format;
    const char* name;
    const char* extension;
};
constexpr std::array<FormatName, 4> kFormats = {{{PixelFormat::uint8, "png8", ".png"},
                                                 {PixelFormat::uint16, "png16", ".png"},
                                                 {PixelFormat::half, "exr-half", ".exr"},
                                                 {PixelFormat::float32, "exr", ".exr"}}};

const FormatName& format_entry(PixelFormat format) {
    for (const FormatName& f : kFormats)
        if (f.format == format) return f;
    fail("unknown pixel format");
}

nlohmann::json directions_json(const DirectionSet& set) {
    nlohmann::json list = nlohmann::json::array();
    for (const Vec3& d : set.vectors()) {
        const Angles a = angles_from_direction(d);
        list.push_back({{"theta_deg", a.theta_deg}, {"phi_deg", a.phi_deg}, {"vector", {d.x, d.y, d.z}}});
    }
    return list;
}

struct StopWorker {};  // unwinds a worker out of render_view when another one failed or a cancel came
}  // namespace

PixelFormat synth_format_from_name(const std::string& name) {
    std::string valid;
    for (const FormatName& f : kFormats) {
        if (name == f.name) return f.format;
        valid += std::string(valid.empty() ? "" : ", ") + f.name;
    }
    fail("unknown image format '", name, "' (valid: ", valid, ")");
}

std::string synth_format_name(PixelFormat format) { return format_entry(format).name; }
std::string synth_file_extension(PixelFormat format) { return format_entry(format).extension; }

void write_synth_bonn(const SynthMaterial& material, const DirectionSet& lights, const DirectionSet& views,
                      const fs::path& out_dir, const SynthWriteOptions& options) {
    require(!lights.empty(), "synthetic BTF: the light direction set is empty");
    require(!views.empty(), "synthetic BTF: the view direction set is empty");
    require(!out_dir.empty(), "synthetic BTF: no output folder given");
    // "out/" names the folder "out": drop the trailing separator so the siblings go beside it.
    const fs::path target = out_dir.filename().empty() ? out_dir.parent_path() : out_dir;
    const std::string where = target.string();
    std::error_code ec;
    if (fs::exists(target)) {
        require(fs::is_directory(target), where, ": exists and is not a folder");
        require(options.overwrite || fs::is_empty(target), where,
                ": already exists and is not empty (asked to replace it, btf-synth --force does)");
    }
    const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
    fs::create_directories(parent, ec);
    require(fs::is_directory(parent), parent.string(), ": cannot create the folder (", ec.message(), ")");

    const std::string name = target.filename().string();
    const fs::path temp = parent / cat(".", name, ".partial-", getpid());
    fs::remove_all(temp, ec);
    require(fs::create_directory(temp, ec), temp.string(), ": cannot create (", ec.message(), ")");

    try {
        std::vector<Angles> light_angles, view_angles;
        for (const Vec3& d : lights.vectors()) light_angles.push_back(angles_from_direction(d));
        for (const Vec3& d : views.vectors()) view_angles.push_back(angles_from_direction(d));
        const std::string extension = synth_file_extension(options.format);
        const std::size_t nl = lights.size(), total = nl * views.size();
        auto file = [&](std::size_t vi, std::size_t li) {
            return temp / bonn_image_path(vi * nl + li, {light_angles[li], view_angles[vi]}, extension);
        };
        // Folders first, so that the workers never race to create them.
        for (std::size_t vi = 0; vi < views.size(); ++vi) {
            fs::create_directories(file(vi, 0).parent_path(), ec);
            require(!ec, file(vi, 0).parent_path().string(), ": cannot create (", ec.message(), ")");
        }

        std::atomic<std::size_t> next_view{0};
        std::atomic<bool> stop{false};
        std::mutex mutex;  // guards done, error and the progress callback
        std::size_t done = 0;
        std::exception_ptr error;
        // Each worker renders whole views: render_view marches the view rays once for all lights.
        auto worker = [&] {
            try {
                for (std::size_t vi = next_view++; vi < views.size() && !stop; vi = next_view++)
                    material.render_view(views[vi], lights.vectors(), [&](std::size_t li, const Image& image) {
                        if (stop) throw StopWorker{};
                        if (options.cancelled && options.cancelled()) {
                            stop = true;
                            throw StopWorker{};
                        }
                        write_image(file(vi, li), image, options.format, Sync::deferred);  // synced once, below
                        const std::lock_guard lock(mutex);
                        ++done;
                        if (options.progress) options.progress(done, total);
                    });
            } catch (const StopWorker&) {
            } catch (...) {
                const std::lock_guard lock(mutex);
                if (!error) error = std::current_exception();
                stop = true;
            }
        };
        const auto n = static_cast<unsigned>(std::min<std::size_t>(thread_count(options.threads), views.size()));
        std::vector<std::thread> pool;
        for (unsigned t = 0; t < n; ++t) pool.emplace_back(worker);
        for (std::thread& t : pool) t.join();
        if (error) std::rethrow_exception(error);
        if (stop) throw Cancelled();

        const SynthOptions& m = material.options();
        const nlohmann::json info = {
            {"generator", "btf synthetic material (compute/synth/synth.h)"},
            {"preset", m.preset},
            {"seed", m.seed},
            {"width", m.width},
            {"height", m.height},
            {"format", synth_format_name(options.format)},
            {"values", "linear radiance under a point light, including the cosine of the light angle "
                       "(not sRGB encoded; integer formats store clamp(value, 0, 1))"},
            {"sample_index", "view_index * light_count + light_index"},
            {"light_count", nl},
            {"view_count", views.size()},
            {"lights", directions_json(lights)},
            {"views", directions_json(views)},
        };
        write_json_durably(temp / "synth.json", info, 2);
        sync_filesystem(temp);  // every image, in one flush, before the folder is moved into place

        // Into place. An existing (empty, or to be replaced) folder is moved aside first, since a
        // folder cannot be renamed over a non-empty one.
        if (fs::exists(target)) {
            const fs::path old = parent / cat(".", name, ".old-", getpid());
            fs::remove_all(old, ec);
            fs::rename(target, old, ec);
            require(!ec, where, ": cannot move the existing folder aside (", ec.message(), ")");
            fs::rename(temp, target, ec);
            if (ec) {
                std::error_code restore;
                fs::rename(old, target, restore);
                fail(where, ": cannot move the new dataset into place (", ec.message(), ")");
            }
            fs::remove_all(old, ec);
        } else {
            fs::rename(temp, target, ec);
            require(!ec, where, ": cannot move the new dataset into place (", ec.message(), ")");
        }
        sync_folder(parent);
    } catch (...) {
        fs::remove_all(temp, ec);
        throw;
    }
}

}  // namespace btf
