// The index map a synthesized surface is (btf-texture makes it, texture/texture_synthesis.h): for
// every output texel the exemplar (model) texel whose model it shows; its file (proto/texture-map.md:
// an OpenEXR image of two 32-bit unsigned channels, X and Y, with what it was made from in its
// header, so that any EXR reader opens it and a renderer refuses a map of another model); and the
// lookup a renderer makes through it (map_lookup, the CPU twin of shaders/srbf_material.frag's).
// A library of its own (btf_texture_map: base, model, OpenImageIO) so that renderers link the map
// without the synthesis.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "model/model_file.h"

namespace btf {

// For every output texel, the exemplar texel it takes its model from.
struct TextureMap {
    uint32_t width = 0, height = 0;                  // output
    uint32_t exemplar_width = 0, exemplar_height = 0;
    std::vector<uint32_t> coords;                    // (x, y) per output texel, row-major
    uint32_t x(uint32_t px, uint32_t py) const { return coords[(std::size_t{py} * width + px) * 2]; }
    uint32_t y(uint32_t px, uint32_t py) const { return coords[(std::size_t{py} * width + px) * 2 + 1]; }
};

// Where a renderer reads the model for the surface's texture coordinates (u, v) through the map: the
// map repeats (u and v wrap to [0, 1), u along its rows, v down them, as the model's planes); within
// output texel t = floor((u, v) x the map's size) the exemplar coordinates run on from the texel the
// map names there: (map[t] + the position within t) / the exemplar's size, in [0, 1) of the model's
// finest level. The level of detail and the filtering are then the model's own at those coordinates
// (model_filter.h), with the LOD of the continuous surface coordinates (one output texel advances one
// exemplar texel), never a filtering of the map, whose neighbours may name distant texels.
struct ExemplarCoordinates {
    double u = 0, v = 0;
};
ExemplarCoordinates map_lookup(const TextureMap& map, double u, double v);

struct TextureMapFile {
    TextureMap map;
    std::string source_name, source_key;  // the model's (ModelFile::source_name, source_key)
    uint64_t seed = 0;
    double jitter = 0;
    bool periodic = true;
    uint32_t jitter_min_spacing = 1;  // the levels jittered (SynthesisOptions)
};

// Written beside its target and renamed into place. Throws btf::Error when it cannot be.
void write_texture_map(const std::filesystem::path& file, const TextureMapFile& map);
// Reads and checks it (format, channels, every coordinate inside the exemplar); throws btf::Error
// naming the file and what is wrong.
TextureMapFile read_texture_map(const std::filesystem::path& file);
// The same from a file's bytes in memory (an upload), `name` naming them in errors.
TextureMapFile read_texture_map(std::span<const std::byte> encoded, const std::string& name);
// Throws btf::Error naming both when the map was not made for this model (another size of its
// finest level, or another dataset).
void check_map_fits_model(const TextureMapFile& map, const ModelFile& model, const std::string& map_name);

}  // namespace btf
