// Parsing text (command lines, direction files, HTTP headers): numbers as a whole token or nothing,
// and ASCII case folding.
#pragma once

#include <charconv>
#include <optional>
#include <string>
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

// The text with ASCII letters lowercased (header values and names compare case-insensitively); other
// bytes as they are, whatever the locale.
inline std::string ascii_lower(std::string_view text) {
    std::string out(text);
    for (char& c : out)
        if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
    return out;
}

}  // namespace btf
