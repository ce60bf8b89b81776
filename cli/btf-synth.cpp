// btf-synth: renders a synthetic BTF (compute/synth/synth.h) into a Bonn UBO2003 folder, the project's
// built-in sample and test data of any size with known ground truth.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <glm/geometric.hpp>

#include "cli_common.h"
#include "base/error.h"
#include "base/parse.h"
#include "model/directions.h"
#include "synth/synth.h"

namespace {


btf::DirectionSet directions_option(const std::string& value, const std::string& what) {
    return value == "bonn81" ? btf::DirectionSet::bonn81() : btf::read_direction_file(value, what);
}

}  // namespace

int main(int argc, const char** argv) {
    return btf::run_main("btf-synth", [&]() -> int {
        btf::CommandLine line("btf-synth", "[options] -o OUT_DIR",
                              "Renders a synthetic BTF (a procedural material with known ground truth) into a Bonn UBO2003 folder:\n"
                              "one image per (view, light) pair named 'tvTTT_pvPPP/NNNNN tlTTT plPPP tvTTT pvPPP.png', sample\n"
                              "NNNNN = view * lights + light, plus synth.json recording what it is. Values are linear radiance\n"
                              "including the cosine of the light angle, mostly in [0, 1].");
        btf::SynthOptions options;
        options.preset = "corduroy";
        std::string size_text = "32x32", seed_text = "1", format = "png8", lights_text = "bonn81", views_text = "bonn81", out_dir;
        bool force = false, list_presets = false;
        unsigned threads = 0;
        line.text("--preset", options.preset, "NAME", "Material: corduroy (default), weave, bumps or brushed-metal (see --list-presets)");
        line.text("--size", size_text, "SIZE", "Texels, WxH or N for NxN (default 32x32); features keep their size in texels");
        line.text("--seed", seed_text, "S",
                  "Seed of the material's randomness, an unsigned 64-bit integer (default 1); the same seed gives identical images");
        line.text("--format", format, "F", "Image files: png8 (default), png16, exr-half or exr (float)");
        line.text("--lights", lights_text, "DIRS",
                  "Light directions: bonn81 (default, the 81 Bonn directions) or a file with one direction per line, either "
                  "'x y z' (unit vector, z the normal) or 'theta phi' (degrees), '#' starts a comment");
        line.text("--views", views_text, "DIRS", "View directions, as --lights (default bonn81)");
        line.text("-o", out_dir, "OUT_DIR", "Output folder; written beside it and renamed into place when complete");
        line.flag("--force", force, "Replace OUT_DIR if it exists and is not empty");
        line.number("--threads", threads, "N", 0u, 4096u, "Rendering threads (default 0: one per core)");
        line.flag("--list-presets", list_presets, "List the presets and exit");
        if (!line.parse(argc, argv)) return 0;
        if (list_presets) {
            for (const std::string& name : btf::synth_presets())
                std::printf("%-14s %s\n", name.c_str(), btf::synth_preset_summary(name).c_str());
            return 0;
        }
        if (out_dir.empty()) throw btf::UsageError("no output folder given (-o OUT_DIR)");
        const auto size = btf::cli::parse_size(size_text);
        if (!size) throw btf::UsageError("--size '" + size_text + "' is not WxH or N");
        options.width = size->first;
        options.height = size->second;
        const auto seed = btf::parse_number<uint64_t>(seed_text);
        if (!seed) throw btf::UsageError("--seed '" + seed_text + "' is not an unsigned integer");
        options.seed = *seed;

        btf::SynthWriteOptions write;
        write.format = btf::synth_format_from_name(format);
        write.overwrite = force;
        write.threads = threads;
        const btf::DirectionSet lights = directions_option(lights_text, "light");
        const btf::DirectionSet views = directions_option(views_text, "view");

        const auto start = std::chrono::steady_clock::now();
        const btf::SynthMaterial material = btf::SynthMaterial::create(options);
        btf::cli::install_interrupt_handler();
        btf::cli::Progress progress("synth", lights.size() * views.size());
        write.progress = [&](std::size_t done, std::size_t) { progress.update(done); };
        write.cancelled = [] { return btf::cli::interrupted(); };
        btf::write_synth_bonn(material, lights, views, out_dir, write);
        progress.finish();
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::printf("btf-synth: wrote %zu images (%zu views x %zu lights) of %s %ux%u, seed %llu, %s, to %s in %.2f s\n",
                    lights.size() * views.size(), views.size(), lights.size(), options.preset.c_str(), options.width,
                    options.height, static_cast<unsigned long long>(options.seed),
                    btf::synth_format_name(write.format).c_str(), out_dir.c_str(), seconds);
        return 0;
    });
}
