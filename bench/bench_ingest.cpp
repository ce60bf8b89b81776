// bench_ingest: time and peak resident memory of building a dataset's level store (read every image,
// Lanczos-3 pyramid, texel-major transpose to disk), for several settings side by side in one run.
//
//   bench_ingest DATASET [--work DIR] [--configs fp16:512,fp16:128,fp32:512]
//
// Each configuration runs in a child process so its peak resident memory (ru_maxrss) is its own; the
// store it builds is removed afterwards. Prints one row per configuration and the ratios to the first.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <string>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

#include "base/error.h"
#include "command_line/command_line.h"
#include "data/level_store.h"

namespace fs = std::filesystem;

namespace {

struct Config {
    btf::Precision precision;
    std::size_t budget_mib;
};

struct Result {
    double seconds = 0;
    double peak_mib = 0;
    double store_mib = 0;
};

std::vector<Config> parse_configs(const std::string& text) {
    std::vector<Config> out;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        const auto colon = item.find(':');
        const auto p = btf::parse_precision(item.substr(0, colon));
        btf::require(p.has_value() && colon != std::string::npos, "bad config '", item, "' (expected fp16:MiB or fp32:MiB)");
        out.push_back({*p, std::stoul(item.substr(colon + 1))});
    }
    return out;
}

// Runs one build in a child process; the child reports time and store size through a pipe.
Result run_config(const fs::path& dataset_path, const fs::path& work, const Config& config) {
    int pipe_fd[2];
    btf::require(::pipe(pipe_fd) == 0, "pipe failed");
    const pid_t pid = ::fork();
    btf::require(pid >= 0, "fork failed");
    if (pid == 0) {
        ::close(pipe_fd[0]);
        double msg[2] = {-1, -1};
        try {
            const btf::Dataset dataset = btf::Dataset::open(dataset_path);
            btf::StoreOptions options;
            options.precision = config.precision;
            options.memory_budget_bytes = config.budget_mib << 20;
            const fs::path dir = work / "store";
            const auto start = std::chrono::steady_clock::now();
            const btf::LevelStore store = btf::LevelStore::build(dataset, dir, options);
            msg[0] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            msg[1] = double(store.total_bytes()) / (1 << 20);
            fs::remove_all(dir);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "bench_ingest: error: %s\n", e.what());
        }
        [[maybe_unused]] auto n = ::write(pipe_fd[1], msg, sizeof msg);
        ::_exit(msg[0] < 0 ? 1 : 0);
    }
    ::close(pipe_fd[1]);
    double msg[2] = {-1, -1};
    [[maybe_unused]] auto n = ::read(pipe_fd[0], msg, sizeof msg);
    ::close(pipe_fd[0]);
    int status = 0;
    struct rusage usage {};
    ::wait4(pid, &status, 0, &usage);
    btf::require(WIFEXITED(status) && WEXITSTATUS(status) == 0 && msg[0] >= 0, "configuration failed");
    return {msg[0], double(usage.ru_maxrss) / 1024.0, msg[1]};
}

}  // namespace

int main(int argc, char** argv) {
    return btf::run_main("bench_ingest", [&] {
        btf::CommandLine line("bench_ingest", "DATASET [--work DIR] [--configs fp16:512,fp16:128,fp32:512]",
                              "Builds the level store of DATASET once per configuration (precision:memory budget in MiB),\n"
                              "each in its own process, and prints time, peak resident memory and store size.");
        std::vector<std::string> positional;
        std::string configs = "fp16:512,fp16:128,fp32:512", work_text;
        line.positionals("DATASET", positional, "The dataset, as btf-ingest reads it");
        line.text("--work", work_text, "DIR", "Where the stores are built (default: a new folder in the temporary folder)");
        line.text("--configs", configs, "LIST", "precision:MiB configurations, comma-separated (default fp16:512,fp16:128,fp32:512)");
        if (!line.parse(argc, argv)) return 0;
        if (positional.size() != 1) throw btf::UsageError("expected one DATASET");
        const std::string& dataset = positional[0];
        const fs::path work = work_text.empty() ? fs::temp_directory_path() / ("bench-ingest-" + std::to_string(::getpid())) : fs::path(work_text);
        fs::create_directories(work);
        const btf::Dataset d = btf::Dataset::open(dataset);
        std::printf("dataset: %s\n", d.summary().c_str());
        std::printf("%-12s %10s %14s %12s %10s %10s\n", "config", "time s", "peak RSS MiB", "store MiB", "time x", "RSS x");
        std::vector<Result> results;
        for (const Config& c : parse_configs(configs)) {
            const Result r = run_config(dataset, work, c);
            results.push_back(r);
            std::printf("%s:%-7zu %10.2f %14.1f %12.1f %10.2f %10.2f\n", std::string(btf::precision_name(c.precision)).c_str(),
                        c.budget_mib, r.seconds, r.peak_mib, r.store_mib, r.seconds / results[0].seconds,
                        r.peak_mib / results[0].peak_mib);
            std::fflush(stdout);
        }
        fs::remove_all(work);
        return 0;
    });
}
