// The Bonn UBO2003 on-disk naming: every image's name carries its light and view angles as tokens
// tl (light theta), pl (light phi), tv (view theta), pv (view phi), each followed by degrees.
//
// Real collections spell them differently ("tv000_pv000/00000 tl000 pl000 tv000 pv000.jpg",
// "tl000_pl000_tv000_pv000.png", "tv015_pv060/tl030_pl090.jpg"), so tokens are found by pattern in
// the file name and, for the ones it lacks, in its folders' names, never by position.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "model/directions.h"

namespace btf {

struct BonnAngles {
    Angles light;
    Angles view;
};

// The angles of an image from its path relative to the dataset's root. Returns nullopt when the path
// carries no token at all (a file that is not part of the BTF). Throws btf::Error naming the path
// when only some tokens are present, or a token appears twice with different values.
std::optional<BonnAngles> parse_bonn_path(const std::filesystem::path& relative);

// The path the writers use for sample `index`: "tvTTT_pvPPP/NNNNN tlTTT plPPP tvTTT pvPPP.<extension>"
// (angles as zero-padded integer degrees, with up to 6 decimals where they are not integers).
std::filesystem::path bonn_image_path(std::size_t index, const BonnAngles& angles, std::string_view extension);

// Image file extensions the readers consider (lower case, with the dot).
bool is_image_extension(std::string_view extension);

}  // namespace btf
