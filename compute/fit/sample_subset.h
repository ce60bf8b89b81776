// Which of a dataset's samples (light/view pairs) a step of the fit looks at, and the tile data of
// just those: samples with zero weight are left out of the kernels' work entirely (they cost
// nothing), a random fraction of them makes the fit's cheap first phase, and the pairs held out
// for validation are another subset.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "model/directions.h"
#include "model/srbf_model.h"

namespace btf {

struct SampleSubset {
    std::vector<uint32_t> index;   // into the store's samples, ascending
    std::vector<Vec3> lights, views;
    std::vector<float> weights;    // one per index entry, all > 0; empty when all are 1
    double weight_sum = 0;
    bool all = false;              // every sample, in order (the tile data needs no compaction)

    std::size_t size() const { return index.size(); }
    SampleDirections directions() const { return {lights, views, weights}; }
    // The values of these samples from texel-major data of `texels` texels with `samples` samples x
    // 3 values of `value_bytes` bytes each (the level store's layout): same layout, fewer samples.
    std::vector<std::byte> compact(std::span<const std::byte> data, std::size_t texels, std::size_t samples,
                                   std::size_t value_bytes) const;
};

// The samples with weight > 0 (weights empty: all, weight 1) among `candidates` (empty: all).
SampleSubset weighted_samples(std::span<const Vec3> lights, std::span<const Vec3> views, std::span<const float> weights,
                              std::span<const uint32_t> candidates = {});

// A deterministic pseudo-random choice of round(fraction * n) of the n samples of `from` (at least
// one; fraction >= 1: all of them), the same for the same inputs and seed on every platform.
std::vector<uint32_t> random_samples(const SampleSubset& from, double fraction, uint64_t seed);

// Splits the weighted samples into a training set and `holdout_fraction` held out (0: none).
// Returns {training, holdout}.
std::pair<SampleSubset, SampleSubset> split_holdout(std::span<const Vec3> lights, std::span<const Vec3> views,
                                                    std::span<const float> weights, double holdout_fraction,
                                                    uint64_t seed);

}  // namespace btf
