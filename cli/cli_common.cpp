#include "cli_common.h"

#include <atomic>
#include <cmath>
#include <memory>
#include <csignal>
#include <cstdio>
#include <exception>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "base/resources.h"
#include "model/model_filter.h"
#include "options/fit_option_table.h"
#include "report/fit_report.h"

namespace btf::cli {

FitSettings fit_settings_from(const FitOptionFlags& flags) {
    try {
        return fit_settings_from_json(flags.values());
    } catch (const OptionError& e) {  // the table accepted the value, so only a combination is refused
        const FitOption* o = find_fit_option(e.key());
        throw UsageError(o ? cat(o->flag, std::string(e.what()).substr(e.key().size())) : std::string(e.what()));
    }
}

namespace {
std::atomic<bool> g_interrupted{false};
extern "C" void on_interrupt(int) { g_interrupted = true; }
}  // namespace

void install_interrupt_handler() {
    struct sigaction action {};
    action.sa_handler = on_interrupt;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, nullptr);
    sigaction(SIGTERM, &action, nullptr);
}

bool interrupted() { return g_interrupted; }

FitCallback fit_progress_printer() {
    const bool tty = isatty(fileno(stderr)) != 0;
    auto last_level = std::make_shared<int>(-1), last_decile = std::make_shared<int>(0);
    return [tty, last_level, last_decile](const FitProgress& p) {
        if (interrupted()) return CallbackReturn::abort;
        auto eta = [&] {
            if (p.eta < 0) return std::string("--");
            const long t = std::lround(p.eta);
            return t >= 3600 ? cat(t / 3600, "h", (t % 3600) / 60, "m") : cat(t / 60, "m", t % 60, "s");
        };
        if (tty) {
            std::fprintf(stderr, "\r%3.0f%%  level %u (%u/%u)  tile %u/%u  round %d  active %zu/%zu  RMS %.4f  %.0f s  ETA %s   ",
                         100 * p.done, p.level, p.level_index + 1, p.levels_total, p.tile + 1, p.tiles, p.round, p.active, p.texels,
                         p.rms, p.seconds, eta().c_str());
        } else if (int(p.level) != *last_level || int(10 * p.done) > *last_decile) {  // a line per level and per 10%
            std::fprintf(stderr, "level %u (%u/%u), tile %u/%u, %.0f s, %.0f%% done, ETA %s\n", p.level, p.level_index + 1,
                         p.levels_total, p.tile + 1, p.tiles, p.seconds, 100 * p.done, eta().c_str());
            *last_decile = int(10 * p.done);
        }
        *last_level = int(p.level);
        return CallbackReturn::proceed;
    };
}

void print_fit_result(const FitResult& result, const FitOptions& options, const std::filesystem::path& model_file,
                      const LevelStore& store, const nlohmann::json& report) {
    if (!result.pruned_lobes.empty())
        std::printf("pruned   %zu of %u lobes (each below %g RMS everywhere; no texel's RMS grows by more than %.2g)\n",
                    result.pruned_lobes.size(), options.shape.lobes, options.prune_rms, result.pruned_rms_bound);
    if (result.resumed_tiles) std::printf("resumed  %zu tiles from %s\n", result.resumed_tiles, options.checkpoint.c_str());
    std::printf("\n%6s %11s %10s %10s %9s %11s  %s\n", "level", "size", "RMS", "held-out", "time s", "iterations", "terminations");
    for (const LevelReport& r : result.levels) {
        std::string terms;
        for (std::size_t k = 0; k < kTerminationKinds; ++k)
            if (r.terminations[k]) terms += cat(terms.empty() ? "" : ", ", r.terminations[k], " ", termination_name(Termination(k)));
        std::printf("%6u %5ux%-5u %10.5f %10s %9.2f %11.1f  %s\n", r.level, r.width, r.height, r.rms,
                    options.holdout > 0 ? cat(r.holdout_rms).substr(0, 7).c_str() : "-", r.seconds, r.mean_iterations, terms.c_str());
    }
    FitStages stages;  // where the tiles' time went, every level together (per level: the report's "stages")
    for (const LevelReport& r : result.levels) stages += r.stages;
    if (const double total = stages.total(); total > 0)
        std::printf("time     %.1f s in tiles: objective kernel %.0f%%, Gram kernel %.0f%%, amplitude solves %.0f%%, uploads %.1f%%, "
                    "the rest (L-BFGS, terms) %.0f%%\n",
                    total, 100 * stages.objective / total, 100 * stages.gram / total, 100 * stages.amplitude_solves / total,
                    100 * stages.uploads / total, 100 * stages.other / total);
    if (const auto rendered = report.find("rendered_error"); rendered != report.end() && !rendered->empty()) {
        std::printf("\nrendered error (what the viewer shows, RMS on %d direction pairs; parameters = the sampler filters the "
                    "model's planes,\ntexels = the model at the nearest texels, colours filtered; seam = the blocks across the "
                    "material's edge when it tiles\nagainst those inside, each relative to its own texels' error at "
                    "their centres: 1 is no seam)\n",
                    rendered->front().at("pairs").get<int>());
        std::printf("%6s %11s %9s %23s %23s %21s %21s\n", "level", "size", "centres", "between texels", "between levels",
                    "worst block / median", "seam");
        std::printf("%6s %11s %9s %11s %11s %11s %11s %10s %10s %10s %10s\n", "", "", "", "parameters", "texels", "parameters",
                    "texels", "parameters", "texels", "parameters", "texels");
        // A between-levels figure (null at the coarsest level: "-").
        auto between_levels_rms = [](const nlohmann::json& levels, const char* key) {
            return levels.is_null() ? std::string("-") : cat(levels.at(key).at("rms").get<double>()).substr(0, 7);
        };
        for (const nlohmann::json& r : *rendered) {
            const nlohmann::json& t = r.at("between_texels");
            const nlohmann::json& l = r.at("between_levels");
            auto level_rms = [&](const char* filter) { return between_levels_rms(l, filter); };
            auto ratio = [&](const char* filter) {
                const double median = t.at(filter).at("median_block").get<double>();
                return median > 0 ? t.at(filter).at("worst_block").get<double>() / median : 0.0;
            };
            auto seam = [&](const char* filter) {
                const double x = t.at(filter).value("seam", 0.0);
                char text[32];
                std::snprintf(text, sizeof text, "%.2fx", x);
                return x > 0 ? std::string(text) : std::string("-");
            };
            std::printf("%6d %5dx%-5d %9.5f %11.5f %11.5f %11s %11s %9.1fx %9.1fx %10s %10s\n", r.at("level").get<int>(),
                        r.at("size")[0].get<int>(), r.at("size")[1].get<int>(), r.at("centre_rms").get<double>(),
                        t.at("parameters").at("rms").get<double>(), t.at("texels").at("rms").get<double>(),
                        level_rms("parameters").c_str(), level_rms("texels").c_str(), ratio("parameters"), ratio("texels"),
                        seam("parameters").c_str(), seam("texels").c_str());
        }
        const nlohmann::json& finest = rendered->front();
        std::printf("one progressive frame of texel filtering (the viewer's window while the view moves; a still view "
                    "converges to texels): level %d between texels %.5f, between levels %s\n",
                    finest.at("level").get<int>(), finest.at("between_texels").at("texels_one_frame").at("rms").get<double>(),
                    between_levels_rms(finest.at("between_levels"), "texels_one_frame").c_str());
        if (const auto filter = report.at("settings").find(kViewerFilterKey); filter != report.at("settings").end())
            std::printf("viewers  filter this model with '%s' by default (recorded in it: parameter filtering %s)\n",
                        filter->get<std::string>().c_str(),
                        filter->get<std::string>() == "parameters" ? "shows within 5% of texel filtering's error, noiseless in motion, at about twice the "
                                                                     "frame rate of exact texel sampling"
                                                                   : "would show more error than texel filtering");
    }
    const std::size_t model_bytes = std::filesystem::file_size(model_file), data_bytes = store.total_bytes();
    std::printf("\nmodel    %s: %s (level store %s, %.1fx smaller); fit %.1f s, peak resident memory %s\n", model_file.c_str(),
                format_bytes(model_bytes).c_str(), format_bytes(data_bytes).c_str(), double(data_bytes) / double(model_bytes),
                result.seconds, format_bytes(peak_resident_bytes()).c_str());
    std::printf("images   %s: convergence plot, measured / model / error for representative directions (PNG and float EXR)\n",
                fit_report_dir(model_file).c_str());
    std::printf("report   %s\n", fit_report_file(model_file).c_str());
}

IngestedDataset ingest_dataset(const std::string& path, const DatasetOptions& dataset_options, const StoreOptions& options,
                               const std::string& cache, const std::string& store_dir) {
    Dataset dataset = Dataset::open(path, dataset_options);
    std::printf("dataset  %s\n", dataset.summary().c_str());
    std::fflush(stdout);
    install_interrupt_handler();
    Progress progress("ingest", dataset.sample_count());
    StoreCallbacks callbacks;
    callbacks.progress = [&](std::size_t done, std::size_t) { progress.update(done); };
    callbacks.cancelled = [] { return interrupted(); };
    bool reused = false;
    LevelStore store = !store_dir.empty()
                           ? LevelStore::build(dataset, store_dir, options, callbacks)
                           : LevelStore::open_or_build(dataset, cache.empty() ? default_store_cache() : std::filesystem::path(cache),
                                                       options, callbacks, &reused);
    progress.finish();
    return {std::move(dataset), std::move(store), reused};
}

Progress::Progress(std::string label, std::size_t total)
    : label_(std::move(label)), total_(total), tty_(isatty(STDERR_FILENO) != 0) {}

void Progress::update(std::size_t done) {
    if (total_ == 0) return;
    const std::size_t percent = done * 100 / total_;
    if (tty_) {
        if (percent == last_printed_) return;
        std::fprintf(stderr, "\r%s %zu/%zu (%zu%%)", label_.c_str(), done, total_, percent);
    } else {
        if (last_printed_ != static_cast<std::size_t>(-1) && percent / 10 == last_printed_ / 10) return;
        std::fprintf(stderr, "%s %zu/%zu (%zu%%)\n", label_.c_str(), done, total_, percent);
    }
    last_printed_ = percent;
    std::fflush(stderr);
}

void Progress::finish() {
    if (tty_ && last_printed_ != static_cast<std::size_t>(-1)) std::fprintf(stderr, "\n");
}

std::optional<std::pair<uint32_t, uint32_t>> parse_size(const std::string& text) {
    const auto x = text.find_first_of("xX");
    const auto w = parse_number<uint32_t>(text.substr(0, x));
    const auto h = x == std::string::npos ? w : parse_number<uint32_t>(text.substr(x + 1));
    if (!w || !h) return std::nullopt;
    return std::pair{*w, *h};
}

}  // namespace btf::cli
