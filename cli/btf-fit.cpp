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
#include "error.h"
#include "fit_option_table.h"
#include "fit_report.h"
#include "fitter.h"
#include "level_store.h"
#include "parse.h"
#include "resources.h"
#include "scene_weights.h"

int main(int argc, const char** argv) {
    return btf::cli::run_main("btf-fit", [&]() -> int {
        OIIO::ArgParse ap;
        std::vector<std::string> positional;
        ap.intro("btf-fit: fit a BTF dataset with multivariate Gaussian SRBFs over optimally reparameterized\n"
                 "directions, coarse to fine over its Lanczos-3 mipmap pyramid (thesis chapter 3).\n"
                 "DATASET is a Bonn UBO2003 folder or .zip, or a manifest (see btf-ingest --help).")
            .usage("btf-fit [options] DATASET -o MODEL.btfm")
            .exit_on_error(false);
        ap.arg("filename").hidden().action([&](OIIO::cspan<const char*> a) { positional.emplace_back(a[0]); });
        ap.arg("-o MODEL").help("The model file to write (required); the report goes to MODEL.report.json");
        // The fit options come from the one table that the server and btf-client read too; ArgParse
        // names each by its flag without the dashes ("--c-mip" is ap["c-mip"]).
        for (const btf::FitOption& o : btf::fit_options()) {
            const std::string flag(o.flag), spec = o.metavar.empty() ? flag : flag + " " + std::string(o.metavar);
            auto& arg = ap.arg(spec.c_str()).help(o.help_text());
            switch (o.kind) {
            case btf::FitOptionKind::integer: arg.defaultval(btf::parse_number<int>(o.default_text).value()); break;
            case btf::FitOptionKind::boolean: arg.store_true(); break;
            case btf::FitOptionKind::number:  // real-valued: kept as text, read as doubles below
            case btf::FitOptionKind::word: arg.defaultval(std::string(o.default_text)); break;
            }
        }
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
        auto usage_error = [](const std::string& m) {
            std::fprintf(stderr, "btf-fit: %s (see --help)\n", m.c_str());
            return 2;
        };
        // Real-valued options are taken as text and parsed as doubles (ArgParse keeps floats), so that
        // "--c-mip 1e-5" means exactly FitOptions' 1e-5; NaN marks a value that is not a number.
        auto real = [&](const char* name) {
            return btf::parse_number<double>(ap[name].get<std::string>()).value_or(std::numeric_limits<double>::quiet_NaN());
        };
        if (positional.size() != 1) return usage_error("expected one DATASET");
        const std::string output = ap["o"].get<std::string>();
        if (output.empty()) return usage_error("no model file given (-o MODEL.btfm)");
        btf::FitOptions options;
        options.shape.lobes = uint32_t(std::max(0, ap["lobes"].get<int>()));
        options.shape.modes = uint32_t(std::max(0, ap["modes"].get<int>()));
        const auto reparam = btf::parse_reparam(ap["reparam"].get<std::string>());
        if (!reparam) return usage_error("--reparam must be optimal, halfway or mirror");
        options.shape.reparam = *reparam;
        try {
            options.shape.validate();
        } catch (const btf::Error& e) {
            return usage_error(e.what());
        }
        if (ap["finest-level"].get<int>() < 0) return usage_error("--finest-level must not be negative");
        options.finest_level = uint32_t(ap["finest-level"].get<int>());
        options.coarsest_level = ap["coarsest-level"].get<int>();
        options.iterations = ap["iterations"].get<int>();
        options.em_iterations = ap["em-iterations"].get<int>();
        options.subsample_iterations = ap["subsample-iterations"].get<int>();
        options.subsample_fraction = real("subsample-fraction");
        options.holdout = real("holdout");
        if (options.subsample_iterations < 0) return usage_error("--subsample-iterations must not be negative");
        if (!(options.subsample_fraction > 0 && options.subsample_fraction <= 1))
            return usage_error("--subsample-fraction must lie in (0, 1]");
        if (!(options.holdout >= 0 && options.holdout < 1)) return usage_error("--holdout must lie in [0, 1)");
        options.target_rms = real("target-rms");
        options.prune_rms = real("prune-rms");
        if (!(options.prune_rms >= 0)) return usage_error("--prune-rms must not be negative");
        if (!(options.target_rms >= 0)) return usage_error("--target-rms must not be negative");
        const double max_light = real("max-light-angle"), max_view = real("max-view-angle");
        if (!(max_light > 0 && max_light <= 90) || !(max_view > 0 && max_view <= 90))
            return usage_error("--max-light-angle and --max-view-angle must lie in (0, 90]");
        options.checkpoint = ap["checkpoint"].get<std::string>().empty() ? output + ".checkpoint" : ap["checkpoint"].get<std::string>();
        options.resume = ap["resume"].get<int>() != 0;
        options.variable_projection = ap["no-varpro"].get<int>() == 0;
        if (options.em_iterations < 0) return usage_error("--em-iterations must not be negative");
        options.c_mip = real("c-mip");
        options.c_smooth = real("c-smooth");
        if (!(options.c_mip >= 0 && options.c_smooth >= 0 && std::isfinite(options.c_mip) && std::isfinite(options.c_smooth)))
            return usage_error("--c-mip and --c-smooth must be finite, non-negative numbers");
        const auto precision = btf::parse_precision(ap["precision"].get<std::string>());
        const auto model_precision = btf::parse_precision(ap["model-precision"].get<std::string>());
        if (!precision || !model_precision) return usage_error("precisions are fp16 or fp32");
        if (ap["tile"].get<int>() <= 0) return usage_error("--tile must be positive");
        if (options.iterations <= 0) return usage_error("--iterations must be positive");

        btf::StoreOptions store_options;
        store_options.precision = *precision;
        store_options.tile_size = uint32_t(ap["tile"].get<int>());
        const auto ingested = btf::cli::ingest_dataset(positional[0], ap["srgb"].get<int>() ? btf::Decode::srgb : btf::Decode::stored,
                                                       store_options, ap["cache"].get<std::string>());
        const btf::Dataset& dataset = ingested.dataset;
        const btf::LevelStore& store = ingested.store;
        const bool reused = ingested.reused;
        std::printf("store    %s%s\n", store.summary().c_str(), reused ? " (reused)" : "");
        // The scene's directions: samples outside get weight 0, and the kernels never see them.
        options.weights = btf::scene_weights(store.sample_lights(), store.sample_views(), max_light, max_view);
        if (!options.weights.empty())
            std::printf("samples  %zu of %zu within the scene's directions (light <= %g, view <= %g degrees)\n",
                        std::size_t(std::count(options.weights.begin(), options.weights.end(), 1.0f)), store.sample_count(),
                        max_light, max_view);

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
        int last_level = -1, last_decile = 0;
        btf::FitResult result;
        try {
        result = btf::fit_store(ctx, store, options, [&](const btf::FitProgress& p) {
            if (btf::cli::interrupted()) return btf::CallbackReturn::abort;
            auto eta = [&] {
                if (p.eta < 0) return std::string("--");
                const long t = std::lround(p.eta);
                return t >= 3600 ? btf::cat(t / 3600, "h", (t % 3600) / 60, "m") : btf::cat(t / 60, "m", t % 60, "s");
            };
            if (tty) {
                std::fprintf(stderr, "\r%3.0f%%  level %u (%u/%u)  tile %u/%u  round %d  active %zu/%zu  RMS %.4f  %.0f s  ETA %s   ",
                             100 * p.done, p.level, p.level_index + 1, p.levels_total, p.tile + 1, p.tiles, p.round, p.active,
                             p.texels, p.rms, p.seconds, eta().c_str());
            } else if (int(p.level) != last_level || int(10 * p.done) > last_decile) {  // a line per level and per 10%
                std::fprintf(stderr, "level %u (%u/%u), tile %u/%u, %.0f s, %.0f%% done, ETA %s\n", p.level, p.level_index + 1,
                             p.levels_total, p.tile + 1, p.tiles, p.seconds, 100 * p.done, eta().c_str());
                last_decile = int(10 * p.done);
            }
            last_level = int(p.level);
            return btf::CallbackReturn::proceed;
        });
        } catch (const btf::Cancelled&) {
            std::fprintf(stderr, "\nbtf-fit: interrupted; the finished tiles are recorded in %s: run the same command "
                                 "with --resume to continue\n", options.checkpoint.c_str());
            return 130;
        }
        if (tty) std::fprintf(stderr, "\n");
        if (!result.pruned_lobes.empty())
            std::printf("pruned   %zu of %u lobes (each below %g RMS everywhere; no texel's RMS grows by more than %.2g)\n",
                        result.pruned_lobes.size(), options.shape.lobes, options.prune_rms, result.pruned_rms_bound);
        if (result.resumed_tiles) std::printf("resumed  %zu tiles from %s\n", result.resumed_tiles, options.checkpoint.c_str());

        btf::ModelFile model = result.model;
        model.precision = *model_precision;
        model.color = dataset.decode() == btf::Decode::srgb ? "srgb-decoded" : "stored";
        btf::write_model(output, model);
        std::filesystem::remove_all(options.checkpoint);  // the model holds it all now

        std::printf("\n%6s %11s %10s %10s %9s %11s  %s\n", "level", "size", "RMS", "held-out", "time s", "iterations",
                    "terminations");
        for (const btf::LevelReport& r : result.levels) {
            std::string terms;
            for (std::size_t k = 0; k < btf::kTerminationKinds; ++k)
                if (r.terminations[k])
                    terms += btf::cat(terms.empty() ? "" : ", ", r.terminations[k], " ", btf::termination_name(btf::Termination(k)));
            std::printf("%6u %5ux%-5u %10.5f %10s %9.2f %11.1f  %s\n", r.level, r.width, r.height, r.rms,
                        options.holdout > 0 ? btf::cat(r.holdout_rms).substr(0, 7).c_str() : "-", r.seconds, r.mean_iterations,
                        terms.c_str());
        }
        const std::size_t model_bytes = std::filesystem::file_size(output), data_bytes = store.total_bytes();
        std::printf("\nmodel    %s: %s (level store %s, %.1fx smaller); fit %.1f s, peak resident memory %s\n", output.c_str(),
                    btf::format_bytes(model_bytes).c_str(), btf::format_bytes(data_bytes).c_str(),
                    double(data_bytes) / double(model_bytes), result.seconds,
                    btf::format_bytes(btf::peak_resident_bytes()).c_str());
        const nlohmann::json report = btf::write_fit_report(output, model, result, dataset, store, ctx.describe());
        std::printf("images   %s: convergence plot, measured / model / error for %zu directions\n",
                    btf::fit_report_dir(output).c_str(), report["images"]["comparison"]["samples"].size());
        std::printf("report   %s\n", btf::fit_report_file(output).c_str());
        return 0;
    });
}
