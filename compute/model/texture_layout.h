// Which texture layers a model becomes for a renderer: the mode-angle plane, then the planes of every
// live lobe (its amplitude, then one (centre, bandwidth) plane per mode), in the model file's plane
// order. The viewer uploads these layers as one mipmapped 2-D array texture and
// shaders/srbf_material_eval.glsl reads layer 1 + j (1 + K) + p for live lobe j; btf-export writes one
// file per layer in the same order (proto/export-format.md). One layout, so that an exported model and
// the viewer's textures are the same layers.
//
// A lobe is dead (costs nothing: not uploaded, not looped over) when its amplitude is 0 at every
// texel of every level; the fitter drops pruned lobes from the file already, this catches models that
// zero them instead.
#pragma once

#include <cstdint>
#include <vector>

#include "model/model_file.h"

namespace btf {

struct TextureLayout {
    ModelShape shape;                  // the model's, with lobes = the live count
    std::vector<uint32_t> live_lobes;  // the model's lobe indices, ascending
    std::vector<uint32_t> planes;      // per texture layer, the model plane it holds
};
TextureLayout texture_layout(const ModelFile& model);

}  // namespace btf
