// What the process uses of the machine: resident memory now and at its peak (Linux /proc).
#pragma once

#include <cstddef>

namespace btf {

// Resident set size in bytes now (VmRSS) and the high-water mark since the process started (VmHWM);
// 0 where /proc is unavailable.
std::size_t resident_bytes();
std::size_t peak_resident_bytes();

}  // namespace btf
