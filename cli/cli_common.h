// What the local btf-* commands share: the fit options read as settings, progress lines, the fit's
// summary, the ingest. Their command lines and exit statuses are command_line/command_line.h's.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "command_line/command_line.h"
#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fit_settings.h"

namespace btf::cli {

// The fit's progress on stderr: on a terminal one line rewritten in place (% done, level, tile,
// round, active texels, RMS, elapsed, ETA), otherwise a line per level and per 10%. Aborts the fit
// once interrupted() (install_interrupt_handler first).
FitCallback fit_progress_printer();

// What a finished fit did, on stdout: pruned lobes, resumed tiles, a table of the levels (size, RMS,
// held-out RMS, time, iterations, terminations), a table of the rendered error from the fit's report
// (write_fit_report's "rendered_error"), the model's size against the data's, where the report is.
void print_fit_result(const FitResult& result, const FitOptions& options, const std::filesystem::path& model_file,
                      const LevelStore& store, const nlohmann::json& report);

// The fit options given on the command line (btf-fit's, btf-shard plan's), read as the library reads
// settings: a value or a combination it refuses is a UsageError naming the flag.
FitSettings fit_settings_from(const FitOptionFlags& flags);

// Prints "<label> <done>/<total>" on one terminal line, rewritten in place when stderr is a
// terminal and every ~10% otherwise.
// A size option's "WxH" or "N" (square); nullopt for anything else.
std::optional<std::pair<uint32_t, uint32_t>> parse_size(const std::string& text);

// Installs SIGINT/SIGTERM handlers that set a flag instead of killing the process, so long work can
// stop cleanly (remove partial output, write a checkpoint). interrupted() reads the flag.
void install_interrupt_handler();
bool interrupted();

class Progress {
public:
    Progress(std::string label, std::size_t total);
    void update(std::size_t done);
    void finish();

private:
    std::string label_;
    std::size_t total_;
    std::size_t last_printed_ = static_cast<std::size_t>(-1);
    bool tty_;
};

// A dataset read and its level store built (or found in the cache), with the dataset's summary and
// the ingest progress printed: what btf-ingest does and btf-fit starts with. Installs the interrupt
// handler, so that Ctrl-C cancels the build cleanly. `store_dir` non-empty: build into that new
// folder instead of the cache.
struct IngestedDataset {
    Dataset dataset;
    LevelStore store;
    bool reused = false;
};
IngestedDataset ingest_dataset(const std::string& path, const DatasetOptions& dataset_options, const StoreOptions& options,
                               const std::string& cache, const std::string& store_dir = {});

}  // namespace btf::cli
