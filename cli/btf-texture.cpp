// btf-texture: a surface larger than the measured sample, by appearance-space synthesis over a fitted
// model or a dataset (compute/texture/texture_synthesis.h): writes the index map
// (proto/texture-map.md) and a preview of it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "base/resources.h"
#include "cli_common.h"
#include "image/image.h"
#include "model/model_file.h"
#include "model/model_filter.h"
#include "texture_map/texture_map.h"
#include "texture/texture_synthesis.h"
#include "vk/vulkan.h"

int main(int argc, const char** argv) {
    return btf::run_main("btf-texture", [&]() -> int {
        btf::CommandLine line("btf-texture", "MODEL.btfm|DATASET --size WxH -o MAP.exr [options]",
                              "Synthesises a surface larger than the sample from a fitted model or from its dataset (appearance-space\n"
                              "synthesis after Lefebvre & Hoppe 2006): MAP.exr names, for every output texel, the sample's texel it\n"
                              "shows (proto/texture-map.md), so that a renderer looks the model up through it instead of repeating\n"
                              "the sample. From a model the texels are compared by the model's values at 12 direction pairs; from a\n"
                              "dataset by the measured values of up to 48 of its images. Deterministic for a seed. Also writes\n"
                              "MAP.preview.png: the map applied to the sample seen from above under a light from above (a model), or\n"
                              "to its first image (a dataset).");
        std::vector<std::string> positional;
        std::string out, size_text = "1024", cache, correction = "cpu", device;
        const btf::SynthesisOptions defaults;
        uint64_t seed = defaults.seed;
        double jitter = defaults.jitter;
        uint32_t passes = defaults.passes, jitter_min_spacing = defaults.jitter_min_spacing;
        unsigned threads = 0;
        bool not_periodic = false;
        line.positionals("INPUT", positional,
                         "A model file (.btfm), as btf-fit or btf-client download wrote it, or a dataset as btf-fit reads it");
        line.text("-o", out, "MAP", "The index map to write (.exr; required)");
        line.text("--size", size_text, "WxH", "Output texels, WxH or N for NxN (1 to 16384 per side; default 1024)");
        line.number("--seed", seed, "N", uint64_t{0}, UINT64_MAX,
                    btf::cat("Random seed: the same seed gives the same map (default ", defaults.seed, ")"));
        line.number("--jitter", jitter, "R", 0.0, 1.0,
                    btf::cat("Randomness: each level's coordinates displaced by up to R times its spacing (0 to 1; default ",
                             defaults.jitter, "). More: more variety, fewer long verbatim runs of the sample; less: neighbourhoods "
                             "that match the sample better"));
        line.number("--jitter-min-spacing", jitter_min_spacing, "N", 1u, 65536u,
                    "Jitter only the levels whose spacing is at least N texels (default 1: every level). For a regular "
                    "material (a lattice, ribs), N near its period keeps the structure straight while the coarse levels' "
                    "jitter still breaks the repetition");
        line.number("--passes", passes, "N", 0u, 16u,
                    btf::cat("Correction passes per level (default ", defaults.passes, "; 0: jitter only)"));
        line.flag("--not-periodic", not_periodic,
                  "The sample does not tile: keep every neighbourhood inside it (default: it tiles, as Bonn's do)");
        line.text("--cache", cache, "DIR", "A dataset's folder of cached level stores (default: btf-fit's)");
        line.text("--correction", correction, "WHERE",
                  "Where the correction passes run: 'cpu' (default) or 'vulkan' (the kernel, on --device); the same map either way");
        line.text("--device", device, "D", "With --correction vulkan: the Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
        line.number("--threads", threads, "N", 0u, 4096u, "Threads (default 0: one per core)");
        if (!line.parse(argc, argv)) return 0;
        if (positional.size() != 1) throw btf::UsageError("expected one MODEL file or DATASET");
        if (out.empty()) throw btf::UsageError("no output map given (-o MAP.exr)");
        const auto size = btf::cli::parse_size(size_text);
        if (!size || size->first == 0 || size->second == 0 || size->first > 16384 || size->second > 16384)
            throw btf::UsageError("--size must be WxH or N with 1 to 16384 texels per side, got \"" + size_text + "\"");

        if (correction != "cpu" && correction != "vulkan")
            throw btf::UsageError("--correction must be 'cpu' or 'vulkan', got '" + correction + "'");
        if (!device.empty() && correction != "vulkan") throw btf::UsageError("--device needs --correction vulkan");
        std::optional<btf::vk::Context> ctx;
        if (correction == "vulkan") {
            btf::vk::ContextOptions context_options;
            context_options.device = device;
            ctx.emplace(context_options);
            std::printf("device   %s\n", ctx->describe().c_str());
        }

        const auto start = std::chrono::steady_clock::now();
        // A model, or a dataset through its level store (built, or found in the cache). A dataset's
        // map records no source key: models fitted with other store options have other keys.
        const bool is_model = std::filesystem::path(positional[0]).extension() == ".btfm";
        std::string source_name, source_key;
        const btf::Exemplar exemplar = [&] {
            if (is_model) {
                const btf::ModelFile model = btf::read_model(positional[0]);
                source_name = model.source_name, source_key = model.source_key;
                return btf::exemplar_from_model(model, !not_periodic, threads);
            }
            btf::StoreOptions store_options;
            store_options.threads = threads;
            const auto ingested = btf::cli::ingest_dataset(positional[0], {}, store_options, cache);
            source_name = ingested.dataset.name();
            return btf::exemplar_from_store(ingested.store, !not_periodic, threads);
        }();
        const double appearance_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        btf::SynthesisOptions options;
        options.width = size->first, options.height = size->second;
        options.seed = seed, options.jitter = jitter, options.passes = passes, options.threads = threads;
        options.jitter_min_spacing = jitter_min_spacing;
        options.device = ctx ? &*ctx : nullptr;
        btf::cli::Progress progress("synthesis", exemplar.levels);
        const btf::TextureMap map = btf::synthesize(exemplar, options, [&](uint32_t done, uint32_t) { progress.update(done); });
        progress.finish();
        const double total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

        btf::TextureMapFile file{map, source_name, source_key, seed, jitter, !not_periodic, jitter_min_spacing};
        btf::write_texture_map(out, file);
        // The preview, through the map: the model from above under a light from above (the first
        // feature pair), or the dataset's first image.
        btf::Image preview(map.width, map.height, 3);
        for (uint32_t y = 0; y < map.height; ++y)
            for (uint32_t x = 0; x < map.width; ++x) {
                const std::size_t t = std::size_t{map.y(x, y)} * exemplar.width + map.x(x, y);
                for (uint32_t c = 0; c < 3; ++c) preview.at(x, y, c) = exemplar.features[t * exemplar.feature_dims + c];
            }
        const std::string preview_file = out + ".preview.png";
        btf::write_image(preview_file, preview, btf::PixelFormat::uint8);

        const auto distances = btf::neighbourhood_distances(exemplar, map);
        std::size_t coherent = 0;
        for (uint32_t y = 0; y < map.height; ++y)
            for (uint32_t x = 0; x + 1 < map.width; ++x)
                coherent += map.x(x + 1, y) == (map.x(x, y) + 1) % map.exemplar_width && map.y(x + 1, y) == map.y(x, y);
        double mean = 0;
        for (double d : distances) mean += d;
        mean /= double(distances.size());
        std::printf("%s  %s: %ux%u texels (%s)\n", is_model ? "model  " : "dataset", positional[0].c_str(), exemplar.width,
                    exemplar.height, exemplar.periodic ? "tiles" : "does not tile");
        std::printf("map      %s: %ux%u texels, seed %llu, jitter %g, %u passes; %.1f%% of horizontal neighbours coherent, mean "
                    "neighbourhood distance %.4g\n",
                    out.c_str(), map.width, map.height, static_cast<unsigned long long>(seed), jitter, passes,
                    100.0 * double(coherent) / double(std::max<std::size_t>(1, std::size_t{map.height} * (map.width - 1))), mean);
        std::printf("preview  %s\n", preview_file.c_str());
        std::printf("time     %.2f s (appearance space %.2f s), peak resident memory %s\n", total_s, appearance_s,
                    btf::format_bytes(btf::peak_resident_bytes()).c_str());
        return 0;
    });
}
