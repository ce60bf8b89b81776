// The progress display of btf-client (uploads, downloads, a job's fit), on stderr. On a terminal: one
// line, redrawn, with a bar. Elsewhere (a log, a pipe): a line each time the phase changes and at a
// further tenth done, at most one every few seconds within a phase, so that logs stay short.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>

namespace btf::client {

class ProgressLine {
public:
    explicit ProgressLine(std::FILE* out = stderr);
    ~ProgressLine() { end(); }
    ProgressLine(const ProgressLine&) = delete;
    ProgressLine& operator=(const ProgressLine&) = delete;

    // done: the share finished, 0..1 (nullopt: unknown, no bar). phase: what is going on ("upload",
    // "level 2"); a new phase always shows. text: the rest of the line.
    void show(std::optional<double> done, const std::string& phase, const std::string& text);
    // Ends the redrawn line (a newline), so that what follows starts on its own.
    void end();

private:
    std::FILE* out_;
    bool tty_;
    bool drawn_ = false;
    std::string phase_;
    int tenth_ = -1;
    std::chrono::steady_clock::time_point printed_;
    std::string unprinted_;  // the latest line not printed (off a terminal)
};

// "12.3 KiB", "1.5 GiB", "512 bytes".
std::string format_bytes(uint64_t bytes);
// "42 s", "3m05s", "1h02m".
std::string format_seconds(double seconds);

}  // namespace btf::client
