#include "progress_line.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace btf::client {

ProgressLine::ProgressLine(std::FILE* out) : out_(out), tty_(isatty(fileno(out)) != 0) {}

void ProgressLine::show(std::optional<double> done, const std::string& phase, const std::string& text) {
    const double share = std::clamp(done.value_or(0.0), 0.0, 1.0);
    std::string percent;
    if (done) {
        char buffer[8];
        std::snprintf(buffer, sizeof buffer, "%3d%%", int(std::floor(100 * share)));
        percent = buffer;
    }
    if (tty_) {
        std::string line = "\r";
        if (done) {
            constexpr int kWidth = 24;
            const int filled = int(std::lround(kWidth * share));
            line += "[" + std::string(std::size_t(filled), '#') + std::string(std::size_t(kWidth - filled), '.') + "] " + percent + "  ";
        }
        line += phase + (text.empty() ? "" : "  " + text) + "\x1b[K";  // erase what a longer line left
        std::fputs(line.c_str(), out_);
        std::fflush(out_);
        drawn_ = true;
        return;
    }
    constexpr auto kSpacing = std::chrono::seconds(3);
    const int tenth = done ? int(std::floor(10 * share)) : -1;
    const auto now = std::chrono::steady_clock::now();
    const std::string line = (done ? percent + "  " : "") + phase + (text.empty() ? "" : "  " + text) + "\n";
    if (phase == phase_ && (tenth <= tenth_ || now - printed_ < kSpacing)) {
        unprinted_ = line;  // shown at the end, so that a log ends with where it got to
        return;
    }
    phase_ = phase, tenth_ = tenth, printed_ = now;
    unprinted_.clear();
    std::fputs(line.c_str(), out_);
    std::fflush(out_);
}

void ProgressLine::end() {
    if (tty_ && drawn_) std::fputc('\n', out_);
    if (!tty_) std::fputs(unprinted_.c_str(), out_);
    std::fflush(out_);
    unprinted_.clear();
    drawn_ = false;
    phase_.clear();
    tenth_ = -1;
}

std::string format_bytes(uint64_t bytes) {
    if (bytes < 1024) return std::to_string(bytes) + " bytes";
    const char* units[] = {"KiB", "MiB", "GiB", "TiB"};
    double value = double(bytes) / 1024;
    std::size_t unit = 0;
    while (value >= 1024 && unit + 1 < std::size(units)) value /= 1024, ++unit;
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, value < 10 ? "%.1f %s" : "%.0f %s", value, units[unit]);
    return buffer;
}

std::string format_seconds(double seconds) {
    const long t = std::lround(std::max(0.0, seconds));
    char buffer[32];
    if (t < 60) std::snprintf(buffer, sizeof buffer, "%ld s", t);
    else if (t < 3600) std::snprintf(buffer, sizeof buffer, "%ldm%02lds", t / 60, t % 60);
    else std::snprintf(buffer, sizeof buffer, "%ldh%02ldm", t / 3600, (t % 3600) / 60);
    return buffer;
}

}  // namespace btf::client
