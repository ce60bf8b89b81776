// What the process uses of the machine: resident memory now and at its peak (Linux /proc), and
// how byte counts are shown.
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

}  // namespace btf
