// What every btf-* command shares: error reporting at the top level and progress lines.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fit_settings.h"

#include <OpenImageIO/argparse.h>

namespace btf::cli {

// A bad command line: run_main prints "<program>: <what> (see --help)" and exits 2.
class UsageError : public Error {
public:
    using Error::Error;
};

// Runs body(); a btf::Error (or any std::exception) is printed as "<program>: error: <what>" on
// stderr and turns into exit code 1, a UsageError into 2.
int run_main(const char* program, const std::function<int()>& body);

// The fit's progress on stderr: on a terminal one line rewritten in place (% done, level, tile,
// round, active texels, RMS, elapsed, ETA), otherwise a line per level and per 10%. Aborts the fit
// once interrupted() (install_interrupt_handler first).
FitCallback fit_progress_printer();

// What a finished fit did, on stdout: pruned lobes, resumed tiles, a table of the levels (size, RMS,
// held-out RMS, time, iterations, terminations), a table of the rendered error from the fit's report
// (write_fit_report's "rendered_error"), the model's size against the data's, where the report is.
void print_fit_result(const FitResult& result, const FitOptions& options, const std::filesystem::path& model_file,
                      const LevelStore& store, const nlohmann::json& report);

// The fit options of the table (fit_option_table.h) as flags of `ap`: btf-fit's and btf-shard plan's.
void add_fit_option_args(OIIO::ArgParse& ap);
// Their values, read as the table reads text and then as the library reads settings: a value it
// refuses is a UsageError naming the flag ("--lobes must be an integer in 1..64, got \"0\"").
FitSettings fit_settings_from_args(OIIO::ArgParse& ap);

// Prints "<label> <done>/<total>" on one terminal line, rewritten in place when stderr is a
// terminal and every ~10% otherwise.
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
IngestedDataset ingest_dataset(const std::string& path, Decode decode, const StoreOptions& options,
                               const std::string& cache, const std::string& store_dir = {});

}  // namespace btf::cli
