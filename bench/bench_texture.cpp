// bench_texture: the time of appearance-space synthesis (compute/texture/texture_synthesis.h) on this
// CPU: the exemplar's appearance space (model features, PCA per level, k-coherence sets), then maps
// of 1024^2 and 4096^2 from it, each with its correction passes on the CPU and in the Vulkan kernel
// side by side in the same run (their ratio, and whether the maps are equal: they must be), the time
// per output texel (whose ratio across sizes says how the finest levels scale), the mean
// neighbourhood distance of each map, the CPU and the device.
//
//   bench_texture [MODEL.btfm] [--sizes 1024,4096] [--exemplar N] [--threads N] [--device D] [--cpu-only]
//
// Without a model: a procedural 256^2 one (bricks of varying colour, J = 20, K = 3 halfway lobes
// with varying widths), the size of the Bonn materials.
#include <chrono>
#include <cstdio>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "base/resources.h"
#include "command_line/command_line.h"
#include "model/model_file.h"
#include "model/srbf_model.h"
#include "texture/texture_synthesis.h"
#include "vk/vulkan.h"

namespace {

btf::ModelFile procedural_model(uint32_t size) {
    const btf::ModelShape shape{20, 3, btf::Reparam::halfway};
    btf::ModelFile m;
    m.shape = shape;
    m.source_name = "procedural bricks";
    btf::ModelLevel level;
    level.width = level.height = size;
    std::vector<double> params;
    for (uint32_t y = 0; y < size; ++y)
        for (uint32_t x = 0; x < size; ++x) {
            std::vector<double> p = btf::default_params(shape);
            const uint32_t row = y / 16, shifted = (x + (row % 2) * 16) % size;
            const bool mortar = y % 16 < 2 || shifted % 32 < 2;
            const uint32_t brick = (row * 7 + shifted / 32 * 3) % 11;
            for (uint32_t j = 0; j < shape.lobes; ++j)
                for (uint32_t c = 0; c < 3; ++c)
                    p[shape.lobe_offset(j) + c] = (mortar ? 0.03 : 0.005 + 0.004 * double((brick + c + j) % 7)) + 0.001 * double((x * 3 + y * 5 + j) % 9);
            params.insert(params.end(), p.begin(), p.end());
        }
    level.planes = btf::params_to_planes(shape, params, std::size_t{size} * size);
    m.levels.push_back(std::move(level));
    return m;
}

double seconds_since(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

int main(int argc, const char** argv) {
    return btf::run_main("bench_texture", [&]() -> int {
        btf::CommandLine line("bench_texture", "[MODEL.btfm] [options]",
                              "Times appearance-space synthesis: the exemplar's appearance space, then maps of each size.");
        std::vector<std::string> positional;
        std::string sizes_text = "1024,4096";
        uint32_t exemplar_size = 256;
        unsigned threads = 0;
        std::string device;
        bool cpu_only = false;
        line.positionals("MODEL", positional, "A model file (default: a procedural 256x256 one)");
        line.text("--sizes", sizes_text, "LIST", "Output sizes, comma-separated (default 1024,4096)");
        line.number("--exemplar", exemplar_size, "N", 8u, 4096u, "The procedural model's size (default 256)");
        line.number("--threads", threads, "N", 0u, 4096u, "Threads (default 0: one per core)");
        line.text("--device", device, "D", "The kernel's Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
        line.flag("--cpu-only", cpu_only, "Only the CPU's correction passes");
        if (!line.parse(argc, argv)) return 0;
        std::optional<btf::vk::Context> ctx;
        if (!cpu_only) {
            btf::vk::ContextOptions o;
            o.device = device;
            ctx.emplace(o);
        }
        const btf::ModelFile model = positional.empty() ? procedural_model(exemplar_size) : btf::read_model(positional.at(0));
        std::printf("cpu       %s, %s, %u hardware threads\n", btf::cpu_model().c_str(), btf::cpu_vector_width().c_str(),
                    std::thread::hardware_concurrency());
        if (ctx) std::printf("device    %s\n", ctx->describe().c_str());
        std::printf("exemplar  %s: %ux%u texels, %s\n", model.source_name.c_str(), model.levels[0].width, model.levels[0].height,
                    model.shape.describe().c_str());
        auto start = std::chrono::steady_clock::now();
        const btf::Exemplar exemplar = btf::exemplar_from_model(model, true, threads);
        std::printf("appearance space  %.2f s (%u levels, features, PCA, k-coherence)\n", seconds_since(start), exemplar.levels);
        std::stringstream list(sizes_text);
        double first_per_texel = 0;
        for (std::string item; std::getline(list, item, ',');) {
            btf::SynthesisOptions options;
            options.width = options.height = static_cast<uint32_t>(std::stoul(item));
            options.threads = threads;
            start = std::chrono::steady_clock::now();
            const btf::TextureMap map = btf::synthesize(exemplar, options);
            const double s = seconds_since(start);
            const double per_texel = s / (double(map.width) * map.height);
            if (first_per_texel == 0) first_per_texel = per_texel;
            const auto distances = btf::neighbourhood_distances(exemplar, map);
            double mean = 0;
            for (double d : distances) mean += d;
            std::printf("synthesis %5ux%-5u cpu    %8.2f s  %7.1f ns per texel  (%.2f x the first size's)  mean neighbourhood distance %.4g\n",
                        map.width, map.height, s, per_texel * 1e9, per_texel / first_per_texel, mean / double(distances.size()));
            if (ctx) {
                options.device = &*ctx;
                start = std::chrono::steady_clock::now();
                const btf::TextureMap on_device = btf::synthesize(exemplar, options);
                const double device_s = seconds_since(start);
                std::printf("synthesis %5ux%-5u vulkan %8.2f s  %7.1f ns per texel  (%.2f x the cpu's)  map %s the cpu's\n", map.width,
                            map.height, device_s, device_s / (double(map.width) * map.height) * 1e9, device_s / s,
                            on_device.coords == map.coords ? "equal to" : "DIFFERENT FROM");
                if (on_device.coords != map.coords) return 1;
            }
        }
        return 0;
    });
}
