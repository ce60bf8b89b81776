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

#include <OpenImageIO/argparse.h>
#include <nlohmann/json.hpp>

#include "cli_common.h"
#include "base/error.h"
#include "base/parse.h"
#include "base/resources.h"
#include "base/version.h"
#include "data/level_store.h"
#include "options/fit_option_table.h"
#include "run/fit_run.h"

int main(int argc, const char** argv) {
    if (btf::print_version_if_asked("btf-fit", argc, argv)) return 0;
    return btf::cli::run_main("btf-fit", [&]() -> int {
        OIIO::ArgParse ap;
        std::vector<std::string> positional;
        ap.intro("btf-fit: fit a BTF dataset with multivariate Gaussian SRBFs over optimally reparameterized\n"
                 "directions, coarse to fine over its Lanczos-3 mipmap pyramid (thesis chapter 3).\n"
                 "DATASET is a Bonn UBO2003 folder or .zip, or a manifest (see btf-ingest --help).")
            .usage("btf-fit [options] DATASET -o MODEL.btfm")
            .exit_on_error(false);
        ap.arg("--version").help("Print the version and the commit it was built from, and exit");
        ap.arg("filename").hidden().action([&](OIIO::cspan<const char*> a) { positional.emplace_back(a[0]); });
        ap.arg("-o MODEL").help("The model file to write (required); the report goes to MODEL.report.json");
        btf::cli::add_fit_option_args(ap);  // the one table that the server and btf-client read too
        ap.arg("--checkpoint DIR").help("Where to record every finished tile (default MODEL.checkpoint; removed when the "
                                        "fit completes)");
        ap.arg("--resume").help("Continue the interrupted fit recorded in the checkpoint (same dataset and settings)")
            .store_true();
        ap.arg("--device D").help("Vulkan device by name or index (default: $BTF_DEVICE, else the best)");
        ap.arg("--cache DIR").help("Folder of cached level stores (default: $BTF_CACHE_DIR or ~/.cache/btf/stores)");
        if (ap.parse_args(argc, argv) < 0) {
            std::fprintf(stderr, "btf-fit: %s\n", ap.geterror().c_str());
            ap.briefusage();
            return 2;
        }
        if (ap.aborted()) return 0;
        if (positional.size() != 1) throw btf::cli::UsageError("expected one DATASET");
        const std::string output = ap["o"].get<std::string>();
        if (output.empty()) throw btf::cli::UsageError("no model file given (-o MODEL.btfm)");
        btf::FitRun run;
        run.settings = btf::cli::fit_settings_from_args(ap);
        run.checkpoint = ap["checkpoint"].get<std::string>().empty() ? output + ".checkpoint" : ap["checkpoint"].get<std::string>();
        run.resume = ap["resume"].get<int>() != 0;
        run.model_file = output;
        const btf::FitSettings& settings = run.settings;
        const auto ingested = btf::cli::ingest_dataset(positional[0], settings.decode, settings.store, ap["cache"].get<std::string>());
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
        context_options.device = ap["device"].get<std::string>();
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
