#include "base/resources.h"

#include <cstdio>
#include <exception>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

#include "base/error.h"

namespace btf {
namespace {
std::size_t status_kib(const std::string& key) {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind(key, 0) == 0) return std::stoull(line.substr(key.size())) * 1024;
    return 0;
}
}  // namespace

std::size_t resident_bytes() { return status_kib("VmRSS:"); }
std::size_t peak_resident_bytes() { return status_kib("VmHWM:"); }

std::string format_bytes(uint64_t bytes) {
    static constexpr const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
    if (bytes < 1024) return cat(bytes, " B");
    auto value = static_cast<double>(bytes);
    std::size_t unit = 0;
    while (value >= 1024 && unit + 1 < std::size(units)) {
        value /= 1024;
        ++unit;
    }
    char text[32];
    std::snprintf(text, sizeof text, value < 10 ? "%.1f %s" : "%.0f %s", value, units[unit]);
    return text;
}

namespace {

// The value of the first line of /proc/cpuinfo whose key is `key` ("model name", "flags", ...); empty
// where there is none.
std::string cpuinfo_field(std::string_view key) {
    std::ifstream in("/proc/cpuinfo");
    for (std::string line; std::getline(in, line);) {
        const std::size_t colon = line.find(':');
        if (colon == std::string::npos) continue;
        const std::string_view name = std::string_view(line).substr(0, colon);
        if (name.substr(0, name.find_last_not_of(" \t") + 1) != key) continue;
        return colon + 2 <= line.size() ? line.substr(colon + 2) : std::string();
    }
    return {};
}

// Whether the CPU's "flags" line lists `flag`.
bool cpu_has(std::string_view flag) {
    static const std::string flags = " " + cpuinfo_field("flags") + " ";
    return flags.find(cat(" ", flag, " ")) != std::string::npos;
}

}  // namespace

std::string cpu_model() {
    const std::string model = cpuinfo_field("model name");
    return model.empty() ? "unknown" : model;
}

std::string cpu_vector_width() {
    if (cpu_has("avx512f")) return "AVX-512 (512-bit)";
    if (cpu_has("avx2")) return "AVX2 (256-bit)";
    if (cpu_has("avx")) return "AVX (256-bit)";
    if (cpu_has("sse2")) return "SSE (128-bit)";
    return "unknown";
}

double cpu_mhz() {
    const std::string mhz = cpuinfo_field("cpu MHz");
    try {
        return mhz.empty() ? 0.0 : std::stod(mhz);
    } catch (const std::exception&) {
        return 0.0;
    }
}

}  // namespace btf
