// btf-ingest: reads a dataset, builds its Lanczos-3 mipmap pyramid into a texel-major level store
// (reused when the same data was ingested before) and prints a summary of both; with --describe,
// says what the dataset holds and builds nothing.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include <OpenImageIO/argparse.h>

#include "cli_common.h"
#include "base/error.h"
#include "base/resources.h"
#include "base/version.h"
#include "data/dataset_description.h"
#include "data/level_store.h"

int main(int argc, const char** argv) {
    if (btf::print_version_if_asked("btf-ingest", argc, argv)) return 0;
    return btf::cli::run_main("btf-ingest", [&]() -> int {
        OIIO::ArgParse ap;
        std::vector<std::string> positional;
        ap.intro("btf-ingest: read a BTF dataset and build its mipmap pyramid as a texel-major level store.\n"
                 "DATASET is a Bonn UBO2003 folder or .zip (image names carrying tl/pl/tv/pv angle tokens),\n"
                 "a manifest .json, or a folder or .zip holding manifest.json (see proto/manifest.md).")
            .usage("btf-ingest [options] DATASET")
            .exit_on_error(false);
        ap.arg("--version").help("Print the version and the commit it was built from, and exit");
        ap.arg("filename").hidden().action([&](OIIO::cspan<const char*> a) { positional.emplace_back(a[0]); });
        ap.arg("--store DIR").help("Build the store into DIR (must not exist) instead of the cache");
        ap.arg("--cache DIR").help("Folder of cached stores, keyed by content (default: $BTF_CACHE_DIR, "
                                   "else ~/.cache/btf/stores)");
        ap.arg("--precision P").help("Stored precision: fp16 (default) or fp32").defaultval(std::string("fp16"));
        ap.arg("--tile N").help("Tile edge in texels (default 32)").defaultval(32);
        ap.arg("--memory-mib N").help("Memory for in-flight image pyramids, MiB (default 512)").defaultval(512);
        ap.arg("--threads N").help("Decoding threads (default: one per core)").defaultval(0);
        ap.arg("--srgb").help("Decode 8/16-bit images from sRGB to linear (default: stored values in [0, 1])")
            .store_true();
        ap.arg("--describe").help("Say what the dataset holds (layout, images as stored, colour space, directions, the values' "
                                  "range over every image and how much is clipped) and build nothing")
            .store_true();
        ap.arg("--json").help("With --describe: the description as one JSON object on stdout").store_true();
        if (ap.parse_args(argc, argv) < 0) {
            std::fprintf(stderr, "btf-ingest: %s\n", ap.geterror().c_str());
            ap.briefusage();
            return 2;
        }
        if (ap.aborted()) return 0;  // --help
        if (positional.size() != 1) {
            std::fprintf(stderr, "btf-ingest: expected one DATASET (got %zu); see --help\n", positional.size());
            return 2;
        }
        const btf::Decode decode = ap["srgb"].get<int>() ? btf::Decode::srgb : btf::Decode::stored;
        if (ap["json"].get<int>() && !ap["describe"].get<int>()) {
            std::fprintf(stderr, "btf-ingest: --json goes with --describe; see --help\n");
            return 2;
        }
        if (ap["describe"].get<int>()) {
            btf::DatasetOptions dataset_options;
            dataset_options.decode = decode;
            const btf::Dataset dataset = btf::Dataset::open(positional[0], dataset_options);
            btf::cli::install_interrupt_handler();
            btf::cli::Progress progress("read", dataset.sample_count());
            const btf::DatasetDescription d = btf::describe_dataset(
                dataset, unsigned(std::max(0, ap["threads"].get<int>())), [&](std::size_t done, std::size_t) { progress.update(done); },
                [] { return btf::cli::interrupted(); });
            progress.finish();
            if (ap["json"].get<int>()) std::printf("%s\n", btf::describe_json(d).dump(1).c_str());
            else std::printf("%s", btf::describe_text(d).c_str());
            return 0;
        }
        const auto precision = btf::parse_precision(ap["precision"].get<std::string>());
        if (!precision) {
            std::fprintf(stderr, "btf-ingest: --precision must be fp16 or fp32\n");
            return 2;
        }
        const int tile = ap["tile"].get<int>(), memory = ap["memory-mib"].get<int>(), threads = ap["threads"].get<int>();
        if (tile <= 0 || memory <= 0 || threads < 0) {
            std::fprintf(stderr, "btf-ingest: --tile and --memory-mib must be positive, --threads not negative\n");
            return 2;
        }

        const auto start = std::chrono::steady_clock::now();
        btf::StoreOptions options;
        options.precision = *precision;
        options.tile_size = static_cast<uint32_t>(tile);
        options.memory_budget_bytes = static_cast<std::size_t>(memory) << 20;
        options.threads = static_cast<unsigned>(threads);
        const auto ingested = btf::cli::ingest_dataset(positional[0], decode, options, ap["cache"].get<std::string>(), ap["store"].get<std::string>());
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
