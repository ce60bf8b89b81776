// Frames per second of the viewer's renderer (client/viewer): the plane, the ~70k-triangle knot and
// the cloth at 512x512 and 1280x720, J = 10 and 20, K = 3, with each of its filtering paths side by
// side (model_filter.h: the sampler blending the planes, or the model at the texels and the colours
// blended, every tap each frame or one per pixel and frame: renderer.h, TexelSampling) and their
// ratios, beside the thesis's table 4.4 (a 2008 GPU, its window size unstated).
// Headless: frames are recorded back to back into one submission and timed on the host, so the
// numbers are the renderer's throughput without presentation.
//
// The model is procedural (256x256 texels, every level to 1x1, smoothly varying lobes): the cost per
// pixel depends on J, K and how many pixels the mesh covers, not on the values, and fitting a
// 256x256 J = 20 model on a CPU takes hours. Each row says how much of the image the mesh covers.
//
//   bench_viewer [--quick] [--hd] [--fp16] [--mesh NAME] [--lobes J]
//   --quick: 512x512 only; --hd: 1920x1080 too; --fp16: the planes as half floats on the device
//   (--fp16-textures); --mesh, --lobes: those rows only.
#include <algorithm>
#include <chrono>
#include <sys/resource.h>
#include <cmath>
#include <memory>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "command_line/command_line.h"
#include "model/model_file.h"
#include "offscreen.h"
#include "renderer.h"
#include "base/resources.h"
#include "model/srbf_model.h"
#include "vk/vulkan.h"

namespace {

using namespace btf;
using namespace btf::viewer;

// A model of J lobes, K modes over a size x size level pyramid to 1x1: the default lobe spread with
// amplitudes and bandwidths that vary smoothly over the texture.
ModelFile procedural_model(uint32_t lobes, uint32_t modes, uint32_t size) {
    ModelFile m;
    m.shape = {lobes, modes, Reparam::optimal};
    m.source_name = "procedural";
    const std::vector<double> base = default_params(m.shape);
    for (uint32_t s = size; s >= 1; s /= 2) {
        ModelLevel level;
        level.width = level.height = s;
        std::vector<double> params;
        params.reserve(std::size_t{s} * s * base.size());
        for (uint32_t y = 0; y < s; ++y)
            for (uint32_t x = 0; x < s; ++x) {
                std::vector<double> p = base;
                const double u = (x + 0.5) / s, v = (y + 0.5) / s;
                for (uint32_t j = 0; j < lobes; ++j) {
                    double* lobe = p.data() + m.shape.lobe_offset(j);
                    for (int c = 0; c < 3; ++c)
                        lobe[c] = 0.4 / lobes * (1.2 + std::sin(6.2832 * (u * (j % 3 + 1) + v * (c + 1)) + j));
                    for (uint32_t k = 0; k < modes; ++k) lobe[6 + 4 * k] += 0.5 * std::sin(6.2832 * (2 * u + 3 * v) + k);
                }
                params.insert(params.end(), p.begin(), p.end());
            }
        level.planes = params_to_planes(m.shape, params, std::size_t{s} * s);
        m.levels.push_back(std::move(level));
    }
    return m;
}

// User + system CPU seconds of the process so far (lavapipe's threads included).
double cpu_seconds() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double coverage(const RenderedImage& image) {
    std::size_t lit = 0;
    for (std::size_t i = 0; i < image.rgba.size(); i += 4) lit += (image.rgba[i] + image.rgba[i + 1] + image.rgba[i + 2]) > 0;
    return double(lit) / double(std::size_t{image.width} * image.height);
}

struct Scene {
    const char* mesh;
    SceneSettings settings;
};

}  // namespace

int main(int argc, char** argv) {
    bool quick = false, hd = false, fp16 = false;
    std::string only_mesh;
    uint32_t only_lobes = 0;
    btf::CommandLine line("bench_viewer", "[options]",
                          "Frame times of the viewer's renderer, offscreen, per mesh, lobe count and filtering path.");
    line.flag("--quick", quick, "Fewer frames and scenes (for a smoke run)");
    line.flag("--hd", hd, "Render at 1920x1080 as well");
    line.flag("--fp16", fp16, "Hold the planes as half floats on the device");
    line.text("--mesh", only_mesh, "NAME", "Only this mesh");
    line.number("--lobes", only_lobes, "J", 1u, 64u, "Only this lobe count");
    try {
        if (!line.parse(argc, argv)) return 0;
    } catch (const btf::UsageError& e) {
        std::fprintf(stderr, "bench_viewer: error: %s (see bench_viewer --help)\n", e.what());
        return 2;
    }
    try {
        vk::ContextOptions options;
        options.graphics = true;
        const vk::Context ctx(options);
        std::printf("cpu: %s, %s\ndevice: %s\nplanes on the device: %s\n\n", cpu_model().c_str(),
                    cpu_vector_width().c_str(), ctx.describe().c_str(), fp16 ? "RGBA16F" : "RGBA32F");

        std::vector<Scene> scenes;
        SceneSettings plane;  // the plane filling most of the view, seen at 30 degrees, light above
        plane.camera = {30, 270, 2.5};
        plane.light = {30, 300, 3};
        plane.tiling = 2;
        plane.show_light = false;
        scenes.push_back({"plane", plane});
        SceneSettings knot = plane;
        knot.camera = {60, 270, 2.6};
        scenes.push_back({"knot", knot});
        SceneSettings cloth = plane;
        cloth.camera = {50, 270, 2.6};
        scenes.push_back({"cloth", cloth});

        std::vector<std::pair<uint32_t, uint32_t>> sizes{{512, 512}};
        if (!quick) sizes.emplace_back(1280, 720);
        if (hd) sizes.emplace_back(1920, 1080);
        struct Row {
            std::string mesh;
            std::size_t triangles;
            uint32_t w, h, J;
            double fps[3], covered;  // by Path
        };
        // The paths side by side: parameters, texels (every tap), texels progressive (one tap per pixel and
        // frame, its resolve pass included: what a window draws per frame).
        struct Path {
            const char* name;
            ModelFilter filter;
            TexelSampling sampling;
        };
        const Path paths[3] = {{"parameters", ModelFilter::parameters, TexelSampling::exact},
                               {"texels", ModelFilter::texels, TexelSampling::exact},
                               {"progressive", ModelFilter::texels, TexelSampling::progressive}};
        std::vector<Row> rows;
        for (uint32_t J : {10u, 20u}) {
            if (only_lobes != 0 && J != only_lobes) continue;
            const ModelFile model = procedural_model(J, 3, 256);
            const ModelTextures textures(ctx, model, fp16 ? TextureValues::fp16 : TextureValues::as_model);
            std::vector<std::unique_ptr<OffscreenRenderer>> renderers;
            for (const Path& p : paths)
                renderers.push_back(std::make_unique<OffscreenRenderer>(ctx, textures, TargetPrecision::unorm8, p.filter, p.sampling));
            for (const Scene& s : scenes) {
                if (!only_mesh.empty() && only_mesh != s.mesh) continue;
                const GpuMesh mesh(ctx, load_mesh(s.mesh));
                for (auto [w, h] : sizes) {
                    Row row{s.mesh, mesh.triangle_count(), w, h, J, {0, 0, 0}, coverage(renderers[0]->render_scene(mesh, s.settings, w, h))};
                    // The paths alternately, twice each, so that load on the machine falls on all alike;
                    // the faster round of each counts.
                    for (int round = 0; round < 2; ++round)
                        for (std::size_t path = 0; path < std::size(paths); ++path) {
                            OffscreenRenderer& renderer = *renderers[path];
                            renderer.time_scene(mesh, s.settings, w, h, 2);  // warm up
                            // About 1.5 seconds of frames, at least 4.
                            const double estimate = renderer.time_scene(mesh, s.settings, w, h, 2);
                            const uint32_t frames = uint32_t(std::clamp(1.5 / estimate, 4.0, 5000.0));
                            const double cpu_before = cpu_seconds();
                            const double seconds = renderer.time_scene(mesh, s.settings, w, h, frames);
                            const double cpu_ms = 1e3 * (cpu_seconds() - cpu_before) / frames;
                            row.fps[path] = std::max(row.fps[path], 1.0 / seconds);
                            std::printf("  %-6s %6zu triangles %4ux%-4u J=%-2u K=3 %-10s %8.1f FPS  (%.0f%% of pixels covered, "
                                        "%u frames, %.1f CPU ms per frame)\n",
                                        s.mesh, mesh.triangle_count(), w, h, J, paths[path].name,
                                        1.0 / seconds, 100 * row.covered, frames, cpu_ms);
                            std::fflush(stdout);
                        }
                    rows.push_back(row);
                }
            }
        }
        // The thesis's table 4.4 (2008 GPU; plane 800, bunny 69630, cloth 59168 triangles).
        const auto thesis = [](const std::string& mesh, uint32_t J) {
            if (mesh == "plane") return J == 10 ? 50.23 : 26.10;
            if (mesh == "knot") return J == 10 ? 18.77 : 9.42;
            return J == 10 ? 11.63 : 6.15;
        };
        std::printf("\n| mesh (triangles) | size | J | K | FPS, parameters | FPS, texels | FPS, texels progressive | texels / "
                    "parameters | progressive / parameters | pixels covered | thesis FPS (its mesh) |\n"
                    "|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (const Row& r : rows)
            std::printf("| %s (%zu) | %ux%u | %u | 3 | %.1f | %.1f | %.1f | %.2f | %.2f | %.0f%% | %.2f (%s) |\n", r.mesh.c_str(),
                        r.triangles, r.w, r.h, r.J, r.fps[0], r.fps[1], r.fps[2], r.fps[1] / r.fps[0], r.fps[2] / r.fps[0],
                        100 * r.covered, thesis(r.mesh, r.J), r.mesh == "knot" ? "bunny" : r.mesh.c_str());
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_viewer: error: %s\n", e.what());
        return 1;
    }
}
