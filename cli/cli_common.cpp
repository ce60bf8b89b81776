#include "cli_common.h"

#include <atomic>
#include <csignal>
#include <cstdio>
#include <exception>
#include <unistd.h>

namespace btf::cli {

int run_main(const char* program, const std::function<int()>& body) {
    try {
        return body();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: error: %s\n", program, e.what());
        return 1;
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

IngestedDataset ingest_dataset(const std::string& path, Decode decode, const StoreOptions& options,
                               const std::string& cache, const std::string& store_dir) {
    DatasetOptions dataset_options;
    dataset_options.decode = decode;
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

}  // namespace btf::cli
