// A fitted model as files other tools read (btf-export; the layout is proto/export-format.md):
//
//   DIR/model.json        what the model is: J (live lobes), K, the reparameterization, the tangent
//                         frame, the colour encoding, the levels (dataset level, size, RMS), every
//                         layer's file and channels, the filter, the shader files
//   DIR/planes/LL-*.exr   (or, --format npz, DIR/planes.npz: the same layers and levels as numpy arrays)
//                         one OpenEXR file per texture layer (compute/model/texture_layout.h: the mode
//                         angles, then per live lobe its amplitude and one (centre, bandwidth) per
//                         mode), RGBA, half or float, tiled, with the model's levels as the file's own
//                         mipmap levels (ROUND_DOWN, as the model's pyramid), so that a texture
//                         system's sampler reads them as they are
//   DIR/srbf_model.glsl   the standalone GLSL (OpenGL 4.3+ / Vulkan) that evaluates the model from
//                         those layers as a 2-D array texture: the project's own shader text
//                         (srbf_layout.h, srbf_common.glsl, srbf_material_eval.glsl, concatenated at
//                         build time), after this model's constants and filter
//   DIR/srbf_model_webgl2.glsl  the same text for GLSL ES 3.00 (WebGL2), the level count stated
//   DIR/srbf_model.hlsl   the same evaluation as HLSL (shader model 5.0, for engines' custom nodes),
//                         translated from it by SPIRV-Cross at build time
//   DIR/texture_map.exr   (with ExportOptions::texture_map) a btf-texture map of the model, as
//                         proto/texture-map.md; the shaders then read the model through it
//                         (shaders/srbf_texture_map.glsl: SRBF_TEXTURE_MAP defined, or MAPPED in HLSL)
//
// The export is written into a hidden folder beside DIR and renamed into place when complete: DIR
// is whole or absent, never a part (and must not exist yet).
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/model_file.h"
#include "model/model_filter.h"
#include "model/texture_layout.h"
#include "texture_map/texture_map.h"

namespace btf {

// How the layers' values are stored: as the model file holds them (fp16 models as half, fp32 as
// float), or half or float whatever it holds.
enum class ExportValues { as_model, half, full };

// Where the layers go: one OpenEXR file per layer (planes/NN-*.exr), or one numpy .npz archive
// (planes.npz: an array levelL of shape (layers, height, width, 4) per mip level L, little-endian).
enum class ExportFormat { exr, npz };

struct ExportOptions {
    ExportValues values = ExportValues::as_model;
    ExportFormat format = ExportFormat::exr;
    // The filtering the shader uses; nullopt: the one the fit recommends (recorded in the model),
    // else the viewer's default, as the viewer chooses.
    std::optional<ModelFilter> filter;
    // The source model's file name, recorded in model.json.
    std::string source;
    // A texture map of the model (btf-texture) to write beside it, checked against the model
    // (check_map_fits_model) and named in errors as texture_map_name; null: none.
    const TextureMapFile* texture_map = nullptr;
    std::string texture_map_name;
};

struct ExportSummary {
    std::vector<std::string> files;  // relative to DIR, in the order written
    ModelFilter filter = ModelFilter::texels;
    TextureLayout layout;
    std::vector<uint32_t> padded_levels;  // dataset levels below the model's coarsest, written so that the mip chain is whole
    uint64_t bytes = 0;
};

ExportSummary export_model(const ModelFile& model, const std::filesystem::path& dir, const ExportOptions& options);

// The standalone GLSL that evaluates `layout`'s model with `filter`: the model's constants (MODES,
// REPARAM, LOBES, FILTER_TEXELS), then the shared shader text. The user declares `planes` before it.
// With `texture_map` the text also defines SRBF_TEXTURE_MAP, which keeps srbf_texture_map.glsl's
// exemplar_uv and continuous_exemplar_uv, and the user declares the map as `usampler2D texture_map`
// too; without it, the user may define SRBF_TEXTURE_MAP before the text to the same effect.
std::string standalone_glsl(const TextureLayout& layout, ModelFilter filter, bool texture_map = false);
// The same text for GLSL ES 3.00 (WebGL2), which has no textureQueryLevels: the mip level count
// (`levels`, the exported chain's) is stated as SRBF_LEVELS.
std::string standalone_glsl_es(const TextureLayout& layout, ModelFilter filter, std::size_t levels, bool texture_map = false);
// The same evaluation as HLSL (shader model 5.0): shaders/srbf_model_entry.frag for this mode count
// and family translated by SPIRV-Cross at build time, after the model's LOBES, FILTER_TEXELS and
// MAPPED (`texture_map`: the entry reads the model through the map bound as texture_map, t1).
std::string standalone_hlsl(const TextureLayout& layout, ModelFilter filter, bool texture_map = false);

// The levels the exported files hold below the model's own: where the model stops above 1x1, coarser
// levels down to 1x1 made by averaging 2x2 blocks of the planes with the centres renormalised (rms -1:
// not fitted), so that a mipmapped file's chain is whole; none where the model reaches 1x1.
std::vector<ModelLevel> padding_levels(const ModelFile& model);

}  // namespace btf
