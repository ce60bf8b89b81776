// Surfaces larger than the sample: appearance-space texture synthesis (Lefebvre & Hoppe, SIGGRAPH
// 2006, after their parallel controllable synthesis of 2005) over a fitted model, the thesis's
// §3.3.6. The output is an index map: for every output texel, the exemplar (model) texel whose
// model it shows.
//
// Appearance space. Each exemplar texel's appearance is its model evaluated for kFeaturePairs light
// and view pairs spread over the hemisphere (the BTF, sampled), reduced by PCA to 8 dimensions; then,
// per synthesis level, the 5 x 5 neighbourhood of those (at the level's spacing, over the level's
// Gaussian-stack blur of them) reduced by PCA again to 8 (L&H's appearance vectors). PCA, not the
// thesis's tensor approximation: for a few thousand texels and a few dozen values per texel the
// PCA of the texel-by-value matrix is the optimal linear reduction, and a tensor split of lights and
// views buys nothing at these sizes.
//
// Synthesis, coarse to fine over levels l = 0..L (exemplar spacing h = 2^(L-l), 2^L >= the
// exemplar's larger side): upsample the coordinates (each child = its parent + h x its offset),
// jitter them (up to `jitter` x h, from a hash of the seed, level and texel), then `passes`
// correction passes of four interleaved sub-passes, in which each texel takes, of its candidates
// (the coordinates its 3 x 3 neighbours imply for it, and their k-coherent similar texels), the one
// whose exemplar neighbourhood best matches the synthesized one (sum of squared appearance-vector
// differences over the 8 neighbours). The output wraps (it tiles seamlessly); a periodic exemplar
// wraps too, a non-periodic one keeps every neighbourhood inside it (the Gaussian stack serves its
// coarse levels). Deterministic for a seed, whatever the threads or the device: a sub-pass writes
// only its own texels and reads the grid as it found it.
//
// The correction passes run on the CPU or in a Vulkan kernel (kernels/texture_correction.h: the same
// coordinates bit for bit, their distances in integers); the rest (appearance space, upsampling,
// jitter) on the CPU. Memory per output texel at the finest level: 8 bytes for the coordinates and 8
// for the copy a correction sub-pass reads (on the device too, with the kernel), 8 more while the
// level is upsampled, 8 for the map.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "data/level_store.h"
#include "kernels/texture_correction.h"
#include "model/model_file.h"
#include "texture_map/texture_map.h"

namespace btf {

inline constexpr uint32_t kFeaturePairs = 12;                // direction pairs the model is sampled at
inline constexpr uint32_t kAppearanceDims = kCorrectionDims;  // after each PCA

// An exemplar in appearance space: per texel its features (the model's RGB at the feature pairs,
// row-major, feature_dims each) and, per synthesis level, its appearance vectors.
struct Exemplar {
    uint32_t width = 0, height = 0;
    bool periodic = true;
    uint32_t feature_dims = 0;
    std::vector<float> features;
    uint32_t levels = 0;                           // L + 1
    std::vector<std::vector<float>> appearance;    // [level][texel * kAppearanceDims + d]
    std::vector<uint32_t> similar;                 // k-coherence: per texel kCoherence similar texels (finest level)
    static constexpr uint32_t kCoherence = kCorrectionCoherence;
    uint32_t spacing(uint32_t level) const { return 1u << (levels - 1 - level); }
};

// The exemplar of a model's finest level. Throws btf::Error for a model without texels.
Exemplar exemplar_from_model(const ModelFile& model, bool periodic, unsigned threads = 0);
// The exemplar of a dataset's finest level, from its level store: per texel the measured values of
// up to kDatasetFeatureSamples samples spread evenly over the store's (the data itself, where a
// model's exemplar has the model's values).
inline constexpr uint32_t kDatasetFeatureSamples = 48;
Exemplar exemplar_from_store(const LevelStore& store, bool periodic, unsigned threads = 0);
// The exemplar of given per-texel features (width x height x feature_dims, row-major): for tests and
// for datasets, whose values are features as they are.
Exemplar exemplar_from_features(uint32_t width, uint32_t height, uint32_t feature_dims, std::vector<float> features,
                                bool periodic, unsigned threads = 0);
// The direction pairs the features sample (light, view), in their order.
std::vector<std::pair<Vec3, Vec3>> feature_pairs();

struct SynthesisOptions {
    uint32_t width = 512, height = 512;  // output texels
    uint64_t seed = 1;
    double jitter = 0.5;      // [0, 1]: each level's random displacement, a fraction of its spacing
    uint32_t jitter_min_spacing = 1;  // jitter only the levels of at least this spacing (1: every level)
    uint32_t passes = 4;      // correction passes per level (0: jitter only; 2 in L&H, 4 measured better here)
    unsigned threads = 0;     // 0: one per core
    const vk::Context* device = nullptr;  // the correction passes in its Vulkan kernel; nullptr: on the CPU
};

// Throws btf::Error for a size of 0 or over 16384 per side, a jitter outside [0, 1], an empty
// exemplar. `progress(level, levels)` after each level.
TextureMap synthesize(const Exemplar& exemplar, const SynthesisOptions& options,
                      const std::function<void(uint32_t, uint32_t)>& progress = {});

// The measures the tests and btf-texture report, at the finest level: per output texel, the
// distance between its synthesized neighbourhood and the exemplar neighbourhood its coordinate
// names (what the correction passes minimise; 0 where the output copies the exemplar there).
std::vector<double> neighbourhood_distances(const Exemplar& exemplar, const TextureMap& map);
// Per exemplar texel, the distance of its neighbourhood to the nearest other one (excluding texels
// within 2 of it): how different the exemplar's own neighbourhoods are, the scale of the above.
// Brute force (the exemplar's texel count squared): for tests and small exemplars.
std::vector<double> exemplar_self_distances(const Exemplar& exemplar);

}  // namespace btf
