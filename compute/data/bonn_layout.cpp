#include "data/bonn_layout.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <regex>

#include "base/error.h"
#include "base/parse.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

enum Token { tl, pl, tv, pv, token_count };
constexpr std::array<const char*, token_count> kTokenNames = {"tl", "pl", "tv", "pv"};

using Tokens = std::array<std::optional<double>, token_count>;

// Tokens in one path component. A token is its two letters, not preceded by a letter, optionally
// followed by '_' '-' or '=', then digits with an optional fraction, not followed by a letter or digit.
void scan_component(const std::string& component, Tokens& tokens, const fs::path& whole) {
    static const std::regex pattern(R"((^|[^A-Za-z])(tl|pl|tv|pv)[_=-]?([0-9]+(\.[0-9]+)?)(?![0-9A-Za-z]))",
                                    std::regex::icase);
    for (auto it = std::sregex_iterator(component.begin(), component.end(), pattern); it != std::sregex_iterator();
         ++it) {
        const std::string name = ascii_lower((*it)[2].str());
        const auto index = static_cast<std::size_t>(
            std::find(kTokenNames.begin(), kTokenNames.end(), name) - kTokenNames.begin());
        const double value = std::stod((*it)[3].str());
        if (tokens[index] && *tokens[index] != value)
            fail(whole.string(), ": token '", name, "' appears with two values (", *tokens[index], " and ", value, ")");
        tokens[index] = value;
    }
}

std::string format_angle(double degrees) {
    char buffer[32];
    if (std::abs(degrees - std::round(degrees)) < 1e-9) {
        std::snprintf(buffer, sizeof buffer, "%03d", static_cast<int>(std::round(degrees)));
        return buffer;
    }
    std::snprintf(buffer, sizeof buffer, "%010.6f", degrees);
    std::string s = buffer;
    while (s.back() == '0') s.pop_back();
    return s;
}

}  // namespace

std::optional<BonnAngles> parse_bonn_path(const fs::path& relative) {
    // The file name's tokens win; its folders (innermost first) fill in the ones it lacks.
    Tokens tokens;
    scan_component(relative.stem().string(), tokens, relative);
    for (fs::path folder = relative.parent_path(); !folder.empty() && folder != folder.root_path();
         folder = folder.parent_path()) {
        Tokens outer;
        scan_component(folder.filename().string(), outer, relative);
        for (std::size_t i = 0; i < token_count; ++i)
            if (!tokens[i]) tokens[i] = outer[i];
        if (folder.parent_path() == folder) break;
    }
    const auto found = std::count_if(tokens.begin(), tokens.end(), [](const auto& t) { return t.has_value(); });
    if (found == 0) return std::nullopt;
    if (found < token_count) {
        std::string missing;
        for (std::size_t i = 0; i < token_count; ++i)
            if (!tokens[i]) missing += std::string(missing.empty() ? "" : ", ") + kTokenNames[i];
        fail(relative.string(), ": image name lacks the Bonn angle token(s) ", missing,
             " (expected tl, pl, tv and pv, e.g. 'tl015 pl060 tv030 pv090')");
    }
    BonnAngles angles;
    angles.light = {*tokens[tl], *tokens[pl]};
    angles.view = {*tokens[tv], *tokens[pv]};
    return angles;
}

fs::path bonn_image_path(std::size_t index, const BonnAngles& a, std::string_view extension) {
    const std::string tl_s = format_angle(a.light.theta_deg), pl_s = format_angle(a.light.phi_deg);
    const std::string tv_s = format_angle(a.view.theta_deg), pv_s = format_angle(a.view.phi_deg);
    char number[32];
    std::snprintf(number, sizeof number, "%05zu", index);
    std::string ext(extension);
    if (!ext.empty() && ext.front() != '.') ext.insert(ext.begin(), '.');
    return fs::path(cat("tv", tv_s, "_pv", pv_s)) / cat(number, " tl", tl_s, " pl", pl_s, " tv", tv_s, " pv", pv_s, ext);
}

bool is_image_extension(std::string_view extension) {
    const std::string e = ascii_lower(extension);
    static constexpr std::array<std::string_view, 9> known = {".png", ".jpg",  ".jpeg", ".exr", ".hdr",
                                                               ".tif", ".tiff", ".bmp",  ".pfm"};
    return std::find(known.begin(), known.end(), e) != known.end();
}

}  // namespace btf
