// Parsing text (command lines, direction files, HTTP headers): numbers as a whole token or nothing,
// comma-separated lists of them, and ASCII case folding.
#pragma once

#include <charconv>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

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

// "A,B,..." as numbers of type T, in order; nullopt when any item is not one (an empty item, empty
// text and spaces included).
template <class T>
std::optional<std::vector<T>> parse_number_list(std::string_view text) {
    std::vector<T> values;
    for (std::size_t start = 0;;) {
        const std::size_t comma = text.find(',', start);
        const auto value = parse_number<T>(text.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
        if (!value) return std::nullopt;
        values.push_back(*value);
        if (comma == std::string_view::npos) return values;
        start = comma + 1;
    }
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
