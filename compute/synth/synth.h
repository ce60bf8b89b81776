// The synthetic BTF: a procedural material rendered the way a lab measures one, the project's
// built-in sample and the source of test data of any size with known ground truth.
//
// It is deliberately not the model the fitter uses (sums of Gaussian lobes). A material is a
// periodic (tileable) height field with spatially varying albedo, shaded with a Lambertian term
// plus an anisotropic GGX (Trowbridge-Reitz) lobe with height-correlated Smith masking and
// Schlick Fresnel, whose tangent follows the threads or the brushing. Parallax, masking and
// self-shadowing come from marching the height field:
//
//   - The texel grid is the rectified camera image, as in Bonn UBO2003: texel (x, y) is where its
//     camera ray meets the reference plane (the mean height of the surface) at (x + 0.5, y + 0.5).
//     The ray is marched from above the highest point down to the first point of the surface it
//     meets; that point is what the texel shows (parallax and masking).
//   - From that point a ray toward the light is marched out of the height field: an occluder
//     shadows it. The light is a small disc (1.5 degrees in radius), so shadow edges are soft
//     over a short distance instead of aliased.
//   - Shading uses the normal of the height field (its gradient) at the point found.
//   - One ray per texel: no integration over the pixel's footprint (features are kept at least a
//     texel or two in size for that reason).
//
// Units: x, y and heights are in texels. Directions are unit vectors in the sample's tangent
// frame, the project's convention (DESIGN.md §2, docs/CONVENTIONS.md): z the surface normal, x
// along a row (increasing column), y up the image as displayed (toward row 0, since rows are stored
// top row first); right-handed, as a camera above the sample sees it. A value is the
// radiance reflected toward the view under a distant light of fixed intensity, so it includes the
// cosine of the light angle, like a measured BTF; linear, not sRGB encoded. Each preset is scaled
// so that values sit mostly in [0, 1]; they exceed 1 only in rare highlights (near-mirror pairs of
// the shiny presets, grazing sheen). Rays within a few degrees of the horizon are marched in a
// bounded number of steps: there a light ray that has not left the height field counts as blocked.
//
// A material is fully determined by its SynthOptions: the same options give bit-identical values
// in every run and with any number of threads (noise is a hash of the seed and lattice
// coordinates, never std::random_device or the implementation-defined std distributions); across
// machines, as far as their libm's sin, cos, pow and atan2 agree.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "image/image.h"
#include "model/directions.h"

namespace btf {

struct SynthOptions {
    std::string preset = "corduroy";  // one of synth_presets()
    uint32_t width = 64;              // texels; features keep their size in texels, so a larger
    uint32_t height = 64;             // material shows more of them (whole periods: it tiles)
    uint64_t seed = 1;
};

// The preset names: "corduroy" (parallel ridges, pile in one colour and backing in another),
// "weave" (plain over-under weave of threads in two colours), "bumps" (random bumps, noisy albedo,
// dirt in the hollows), "brushed-metal" (nearly flat, strongly anisotropic highlight along x).
std::vector<std::string> synth_presets();
// A one-line description of a preset, for help texts; throws btf::Error for an unknown name.
std::string synth_preset_summary(const std::string& name);

// The geometry and material of the surface at a texel centre (before parallax: what a camera
// straight above would see there).
struct SynthSurface {
    double height = 0;  // texels above the reference plane
    Vec3 normal{0, 0, 1};
    Vec3 albedo{0, 0, 0};  // diffuse albedo, RGB
};

class SynthMaterial {
public:
    // Precomputes the height field, normals, albedo and tangents. Throws btf::Error for an unknown
    // preset (naming the valid ones) and for a zero or too large size (more than 4096 texels a side).
    static SynthMaterial create(const SynthOptions& options);

    const SynthOptions& options() const;
    uint32_t width() const { return options().width; }
    uint32_t height() const { return options().height; }

    // The ground truth: the RGB value of texel (x, y) for unit directions `light` and `view`. A light
    // or view at or below the horizon (z <= 0) gives 0. Throws btf::Error when (x, y) is outside.
    Vec3 evaluate(uint32_t x, uint32_t y, const Vec3& light, const Vec3& view) const;

    // The image (RGB, width x height) for one direction pair; pixel (x, y) equals evaluate(x, y, ...)
    // rounded to float. Rows are spread over `threads` threads (0: one per core).
    Image render(const Vec3& light, const Vec3& view, unsigned threads = 0) const;

    // The images of one view under each light, in order, handed to `sink` as they are done (on the
    // calling thread). Marches the view rays once for all lights, so it is much faster than calling
    // render() per light. The same values as render().
    void render_view(const Vec3& view, std::span<const Vec3> lights,
                     const std::function<void(std::size_t light_index, const Image& image)>& sink) const;

    // The height field and material at texel (x, y)'s centre, for tests and inspection. Throws
    // btf::Error when (x, y) is outside.
    SynthSurface surface(uint32_t x, uint32_t y) const;

private:
    struct Impl;  // the precomputed fields and the marching and shading (synth.cpp)
    explicit SynthMaterial(std::shared_ptr<const Impl> impl);
    std::shared_ptr<const Impl> impl_;  // immutable, so copies share it
};

// Formats the Bonn writer produces, by the names the command line uses: "png8", "png16" (PNG),
// "exr-half", "exr" (OpenEXR, half and float).
PixelFormat synth_format_from_name(const std::string& name);  // throws btf::Error naming the valid ones
std::string synth_format_name(PixelFormat format);
std::string synth_file_extension(PixelFormat format);  // ".png" or ".exr"

struct SynthWriteOptions {
    PixelFormat format = PixelFormat::uint8;
    // Replace an existing non-empty out_dir; without it the writer refuses (an empty folder is fine).
    bool overwrite = false;
    unsigned threads = 0;  // each renders whole views; 0: one per core
    // Called (from any thread, serialised) after each image with (images written, total).
    std::function<void(std::size_t done, std::size_t total)> progress;
    // Polled between images; returning true cancels: the writer stops, removes what it wrote and
    // throws btf::Cancelled.
    std::function<bool()> cancelled;
};

// Writes every (view, light) image of `material` in the Bonn UBO2003 layout: sample index
// view_index * lights.size() + light_index, at bonn_image_path(index, angles, extension), plus
// synth.json recording the preset, seed, size, format and directions. Everything is written into a
// temporary folder beside out_dir and renamed into place at the end, so out_dir never holds a
// partial dataset: on error or cancellation the temporary folder is removed. (When replacing an
// existing out_dir, the old one is moved aside first, so for a moment neither exists.)
void write_synth_bonn(const SynthMaterial& material, const DirectionSet& lights, const DirectionSet& views,
                      const std::filesystem::path& out_dir, const SynthWriteOptions& options = {});

}  // namespace btf
