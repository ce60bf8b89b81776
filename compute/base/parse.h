// Parsing numbers from text (command lines, direction files): a whole token or nothing.
#pragma once

#include <charconv>
#include <optional>
#include <string_view>
#include <system_error>

namespace btf {

// The token as a number of type T; nullopt when it is not one (trailing characters included).
template <class T>
std::optional<T> parse_number(std::string_view token) {
    T value{};
    const char* end = token.data() + token.size();
    const auto [ptr, ec] = std::from_chars(token.data(), end, value);
    if (ec != std::errc() || ptr != end) return std::nullopt;
    return value;
}

}  // namespace btf
