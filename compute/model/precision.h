// The precision in which sample data is stored on disk and sent to the device.
#pragma once

#include <cstddef>
#include <optional>
#include <string_view>

namespace btf {

// fp16: IEEE half (Imath::half bit patterns), the default for the level store (half the I/O and
// memory, ~3 significant digits: far below the fit's error). fp32: IEEE float.
enum class Precision { fp16, fp32 };

constexpr std::size_t bytes_per_value(Precision p) { return p == Precision::fp16 ? 2 : 4; }
constexpr std::string_view precision_name(Precision p) { return p == Precision::fp16 ? "fp16" : "fp32"; }
inline std::optional<Precision> parse_precision(std::string_view s) {
    if (s == "fp16") return Precision::fp16;
    if (s == "fp32") return Precision::fp32;
    return std::nullopt;
}

}  // namespace btf
