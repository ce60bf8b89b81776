// btf-ingest: reads a dataset, builds its Lanczos-3 mipmap pyramid into a texel-major level store
// (reused when the same data was ingested before) and prints a summary of both; with --describe,
// says what the dataset holds and builds nothing.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "cli_common.h"
#include "base/error.h"
#include "base/resources.h"
#include "data/dataset_description.h"
#include "data/level_store.h"
#include "options/fit_option_table.h"

int main(int argc, const char** argv) {
    return btf::run_main("btf-ingest", [&]() -> int {
        btf::CommandLine line("btf-ingest", "[options] DATASET",
                              "Reads a BTF dataset and builds its mipmap pyramid as a texel-major level store.");
        std::vector<std::string> positional;
        std::string store_dir, cache, precision_name = "fp16", colour_space = "auto";
        uint32_t tile = 32, memory_mib = 512, threads = 0;
        bool srgb = false, describe = false, json = false;
        line.positionals("DATASET", positional,
                         "a Bonn UBO2003 folder or .zip (image names carrying tl/pl/tv/pv angle tokens), a manifest .json, a "
                         "folder or .zip holding manifest.json (see proto/manifest.md), or a Bonn UBO2014 .btf file (DFMF or "
                         "FMF, decoded as it is read)");
        line.text("--store", store_dir, "DIR", "Build the store into DIR (must not exist) instead of the cache");
        line.text("--cache", cache, "DIR", "Folder of cached stores, keyed by content (default: $BTF_CACHE_DIR, else ~/.cache/btf/stores)");
        line.text("--precision", precision_name, "P", "Stored precision: fp16 (default) or fp32");
        line.number("--tile", tile, "N", 1u, 4096u, "Tile edge in texels (default 32)");
        line.number("--memory-mib", memory_mib, "N", 1u, 1u << 24, "Memory for in-flight image pyramids, MiB (default 512)");
        line.number("--threads", threads, "N", 0u, 4096u, "Decoding threads (default 0: one per core)");
        line.flag("--srgb", srgb, "Decode 8/16-bit images from sRGB to linear (default: stored values in [0, 1])");
        line.text("--color-space", colour_space, "C", btf::find_fit_option("color_space")->help_text());
        line.flag("--describe", describe,
                  "Say what the dataset holds (layout, images as stored, colour space, directions, the values' range over every "
                  "image and how much is clipped) and build nothing");
        line.flag("--json", json, "With --describe: the description as one JSON object on stdout");
        if (!line.parse(argc, argv)) return 0;
        if (positional.size() != 1) throw btf::UsageError(btf::cat("expected one DATASET (got ", positional.size(), ")"));
        btf::DatasetOptions dataset_options;
        dataset_options.decode = srgb ? btf::Decode::srgb : btf::Decode::stored;
        const auto colours = btf::parse_colours(colour_space);
        if (!colours) throw btf::UsageError("--color-space must be auto, rgb or xyz, got \"" + colour_space + "\"");
        dataset_options.colours = *colours;
        if (json && !describe) throw btf::UsageError("--json goes with --describe");
        if (describe) {
            const btf::Dataset dataset = btf::Dataset::open(positional[0], dataset_options);
            btf::cli::install_interrupt_handler();
            btf::cli::Progress progress("read", dataset.sample_count());
            const btf::DatasetDescription d = btf::describe_dataset(
                dataset, threads, [&](std::size_t done, std::size_t) { progress.update(done); }, [] { return btf::cli::interrupted(); });
            progress.finish();
            if (json) std::printf("%s\n", btf::describe_json(d).dump(1).c_str());
            else std::printf("%s", btf::describe_text(d).c_str());
            return 0;
        }
        const auto precision = btf::parse_precision(precision_name);
        if (!precision) throw btf::UsageError("--precision must be fp16 or fp32, got \"" + precision_name + "\"");

        const auto start = std::chrono::steady_clock::now();
        btf::StoreOptions options;
        options.precision = *precision;
        options.tile_size = tile;
        options.memory_budget_bytes = std::size_t(memory_mib) << 20;
        options.threads = threads;
        const auto ingested = btf::cli::ingest_dataset(positional[0], dataset_options, options, cache, store_dir);
        const btf::LevelStore& store = ingested.store;
        const bool reused = ingested.reused;
        const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

        std::printf("store    %s%s\n", store.summary().c_str(), reused ? " (reused: same content ingested before)" : "");
        for (std::size_t l = 0; l < store.level_count(); ++l) {
            const auto s = store.level_size(l);
            std::printf("  level %2zu  %5u x %-5u  %4u tiles\n", l, s.width, s.height, store.tiles_x(l) * store.tiles_y(l));
        }
        std::printf("time     %.2f s, peak resident memory %s\n", seconds,
                    btf::format_bytes(btf::peak_resident_bytes()).c_str());
        return 0;
    });
}
