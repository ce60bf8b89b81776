// What the process uses of the machine: resident memory now and at its peak (Linux /proc), how byte
// counts are shown, and which CPU it runs on (benchmarks print it beside their numbers).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace btf {

// Resident set size in bytes now (VmRSS) and the high-water mark since the process started (VmHWM);
// 0 where /proc is unavailable.
std::size_t resident_bytes();
std::size_t peak_resident_bytes();

// A byte count for people: "812 B", "3.4 MiB", "57 GiB".
std::string format_bytes(uint64_t bytes);

// The CPU's model name (/proc/cpuinfo), "unknown" where it cannot be read.
std::string cpu_model();
// The widest vector instructions the CPU has, which decide how fast lavapipe and the native code run
// here: "AVX-512 (512-bit)", "AVX2 (256-bit)", "AVX (256-bit)", "SSE (128-bit)" or "unknown".
std::string cpu_vector_width();
// The CPU's nominal clock from /proc/cpuinfo ("cpu MHz"), 0 where it cannot be read.
double cpu_mhz();

}  // namespace btf
