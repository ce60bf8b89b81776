// What every btf-* command shares: error reporting at the top level and progress lines.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "dataset.h"
#include "level_store.h"

namespace btf::cli {

// Runs body(); a btf::Error (or any std::exception) is printed as "<program>: error: <what>" on
// stderr and turns into exit code 1. Bad command lines should return 2 from body.
int run_main(const char* program, const std::function<int()>& body);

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
