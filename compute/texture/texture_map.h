// The index map's file (proto/texture-map.md): an OpenEXR image of two 32-bit unsigned channels, X
// and Y, the exemplar texel of every output texel, with what it was made from in its header, so that
// any EXR reader opens it and a renderer refuses a map of another model.
#pragma once

#include <filesystem>
#include <string>

#include "model/model_file.h"
#include "texture/texture_synthesis.h"

namespace btf {

struct TextureMapFile {
    TextureMap map;
    std::string source_name, source_key;  // the model's (ModelFile::source_name, source_key)
    uint64_t seed = 0;
    double jitter = 0;
    bool periodic = true;
};

// Written beside its target and renamed into place. Throws btf::Error when it cannot be.
void write_texture_map(const std::filesystem::path& file, const TextureMapFile& map);
// Reads and checks it (format, channels, every coordinate inside the exemplar); throws btf::Error
// naming the file and what is wrong.
TextureMapFile read_texture_map(const std::filesystem::path& file);
// Throws btf::Error naming both when the map was not made for this model (another size of its
// finest level, or another dataset).
void check_map_fits_model(const TextureMapFile& map, const ModelFile& model, const std::string& map_name);

}  // namespace btf
