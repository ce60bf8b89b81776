// btf-synth: renders a synthetic BTF (compute/synth/synth.h) into a Bonn UBO2003 folder, the project's
// built-in sample and test data of any size with known ground truth.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include <OpenImageIO/argparse.h>
#include <glm/geometric.hpp>

#include "cli_common.h"
#include "base/error.h"
#include "base/parse.h"
#include "base/version.h"
#include "model/directions.h"
#include "synth/synth.h"

namespace {

// "WxH" or "N" (square).
std::optional<std::pair<uint32_t, uint32_t>> parse_size(const std::string& text) {
    const auto x = text.find_first_of("xX");
    const auto w = btf::parse_number<uint32_t>(text.substr(0, x));
    const auto h = x == std::string::npos ? w : btf::parse_number<uint32_t>(text.substr(x + 1));
    if (!w || !h) return std::nullopt;
    return std::pair{*w, *h};
}


btf::DirectionSet directions_option(const std::string& value, const std::string& what) {
    return value == "bonn81" ? btf::DirectionSet::bonn81() : btf::read_direction_file(value, what);
}

}  // namespace

int main(int argc, const char** argv) {
    if (btf::print_version_if_asked("btf-synth", argc, argv)) return 0;
    return btf::cli::run_main("btf-synth", [&]() -> int {
        OIIO::ArgParse ap;
        ap.intro("btf-synth: render a synthetic BTF (a procedural material with known ground truth) into a\n"
                 "Bonn UBO2003 folder: one image per (view, light) pair named\n"
                 "'tvTTT_pvPPP/NNNNN tlTTT plPPP tvTTT pvPPP.png', sample NNNNN = view * lights + light,\n"
                 "plus synth.json recording what it is. Values are linear radiance including the cosine of\n"
                 "the light angle, mostly in [0, 1].")
            .usage("btf-synth [options] -o OUT_DIR")
            .exit_on_error(false);
        ap.arg("--version").help("Print the version and the commit it was built from, and exit");
        ap.arg("--preset NAME").help("Material: corduroy (default), weave, bumps or brushed-metal (see --list-presets)")
            .defaultval(std::string("corduroy"));
        ap.arg("--size SIZE").help("Texels, WxH or N for NxN (default 32x32); features keep their size in texels")
            .defaultval(std::string("32x32"));
        ap.arg("--seed S").help("Seed of the material's randomness, an unsigned 64-bit integer (default 1); "
                                "the same seed gives identical images").defaultval(std::string("1"));
        ap.arg("--format F").help("Image files: png8 (default), png16, exr-half or exr (float)")
            .defaultval(std::string("png8"));
        ap.arg("--lights DIRS").help("Light directions: bonn81 (default, the 81 Bonn directions) or a file with one "
                                     "direction per line, either 'x y z' (unit vector, z the normal) or 'theta phi' "
                                     "(degrees), '#' starts a comment").defaultval(std::string("bonn81"));
        ap.arg("--views DIRS").help("View directions, as --lights (default bonn81)").defaultval(std::string("bonn81"));
        ap.arg("-o OUT_DIR").help("Output folder; written beside it and renamed into place when complete");
        ap.arg("--force").help("Replace OUT_DIR if it exists and is not empty").store_true();
        ap.arg("--threads N").help("Rendering threads (default 0: one per core)").defaultval(0);
        ap.arg("--list-presets").help("List the presets and exit").store_true();
        if (ap.parse_args(argc, argv) < 0) {
            std::fprintf(stderr, "btf-synth: %s\n", ap.geterror().c_str());
            ap.briefusage();
            return 2;
        }
        if (ap.aborted()) return 0;  // --help
        if (ap["list-presets"].get<int>()) {
            for (const std::string& name : btf::synth_presets())
                std::printf("%-14s %s\n", name.c_str(), btf::synth_preset_summary(name).c_str());
            return 0;
        }

        auto usage_error = [](const std::string& message) {
            std::fprintf(stderr, "btf-synth: %s; see --help\n", message.c_str());
            return 2;
        };
        const std::string out_dir = ap["o"].get<std::string>();
        if (out_dir.empty()) return usage_error("no output folder given (-o OUT_DIR)");
        btf::SynthOptions options;
        options.preset = ap["preset"].get<std::string>();
        const std::string size_text = ap["size"].get<std::string>();
        const auto size = parse_size(size_text);
        if (!size) return usage_error("--size '" + size_text + "' is not WxH or N");
        options.width = size->first;
        options.height = size->second;
        const std::string seed_text = ap["seed"].get<std::string>();
        const auto seed = btf::parse_number<uint64_t>(seed_text);
        if (!seed) return usage_error("--seed '" + seed_text + "' is not an unsigned integer");
        options.seed = *seed;
        const int threads = ap["threads"].get<int>();
        if (threads < 0) return usage_error("--threads must not be negative");

        btf::SynthWriteOptions write;
        write.format = btf::synth_format_from_name(ap["format"].get<std::string>());
        write.overwrite = ap["force"].get<int>() != 0;
        write.threads = static_cast<unsigned>(threads);
        const btf::DirectionSet lights = directions_option(ap["lights"].get<std::string>(), "light");
        const btf::DirectionSet views = directions_option(ap["views"].get<std::string>(), "view");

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
