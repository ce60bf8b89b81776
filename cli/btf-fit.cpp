// btf-fit: fits a dataset with the SRBF model, coarse to fine, and writes the model file
// (proto/model-format.md) and a JSON report beside it.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <unistd.h>
#include <cstdio>
#include <limits>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_common.h"
#include "base/error.h"
#include "base/parse.h"
#include "base/resources.h"
#include "data/level_store.h"
#include "options/fit_option_table.h"
#include "run/fit_run.h"

int main(int argc, const char** argv) {
    return btf::run_main("btf-fit", [&]() -> int {
        btf::CommandLine line("btf-fit", "[options] DATASET -o MODEL.btfm",
                              "Fits a BTF dataset with multivariate Gaussian SRBFs over optimally reparameterized directions,\n"
                              "coarse to fine over its Lanczos-3 mipmap pyramid (thesis chapter 3).");
        std::vector<std::string> positional;
        std::string output, checkpoint, device, cache;
        bool resume = false;
        line.positionals("DATASET", positional, "a Bonn UBO2003 folder or .zip, a manifest, or a UBO2014 .btf file (see btf-ingest --help)");
        line.text("-o", output, "MODEL", "The model file to write (required); the report goes to MODEL.report.json");
        line.text("--checkpoint", checkpoint, "DIR", "Where to record every finished tile (default MODEL.checkpoint; removed when the fit completes)");
        line.flag("--resume", resume, "Continue the interrupted fit recorded in the checkpoint (same dataset and settings)");
        line.text("--device", device, "D", "Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
        line.text("--cache", cache, "DIR", "Folder of cached level stores (default: $BTF_CACHE_DIR or ~/.cache/btf/stores)");
        const btf::FitOptionFlags fit_flags(line, "fit options (the one table that the server and btf-client read too)");
        if (!line.parse(argc, argv)) return 0;
        if (positional.size() != 1) throw btf::UsageError("expected one DATASET");
        if (output.empty()) throw btf::UsageError("no model file given (-o MODEL.btfm)");
        btf::FitRun run;
        run.settings = btf::cli::fit_settings_from(fit_flags);
        run.checkpoint = checkpoint.empty() ? output + ".checkpoint" : checkpoint;
        run.resume = resume;
        run.model_file = output;
        const btf::FitSettings& settings = run.settings;
        const auto ingested = btf::cli::ingest_dataset(positional[0], btf::dataset_options(settings), settings.store, cache);
        run.dataset = &ingested.dataset;
        const btf::LevelStore& store = ingested.store;
        std::printf("store    %s%s\n", store.summary().c_str(), ingested.reused ? " (reused)" : "");
        // The scene's directions: samples outside get weight 0, and the kernels never see them.
        const btf::FitOptions options = btf::fit_run_options(run, store);
        if (!options.weights.empty())
            std::printf("samples  %zu of %zu within the scene's directions (light <= %g, view <= %g degrees)\n",
                        std::size_t(std::count(options.weights.begin(), options.weights.end(), 1.0f)), store.sample_count(),
                        settings.max_light_angle, settings.max_view_angle);

        btf::vk::ContextOptions context_options;
        context_options.device = device;
        const btf::vk::Context ctx(context_options);
        std::printf("device   %s\n", ctx.describe().c_str());
        std::fflush(stdout);
        std::printf("model    %s, levels %u..%s, c_mip %g, c_smooth %g, %d iterations\n", options.shape.describe().c_str(),
                    options.finest_level, options.coarsest_level < 0 ? "1x1" : std::to_string(options.coarsest_level).c_str(),
                    options.c_mip, options.c_smooth, options.iterations);
        std::fflush(stdout);

        const bool tty = isatty(fileno(stderr)) != 0;
        btf::FinishedFit finished;
        try {
            finished = btf::run_fit(ctx, store, run, btf::cli::fit_progress_printer());
        } catch (const btf::Cancelled&) {
            std::fprintf(stderr, "\nbtf-fit: interrupted; the finished tiles are recorded in %s: run the same command "
                                 "with --resume to continue\n", options.checkpoint.c_str());
            return 130;
        }
        if (tty) std::fprintf(stderr, "\n");
        btf::cli::print_fit_result(finished.result, options, output, store, finished.written->report);
        return 0;
    });
}
