#include "fit/sample_subset.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include "base/error.h"

namespace btf {

SampleSubset weighted_samples(std::span<const Vec3> lights, std::span<const Vec3> views, std::span<const float> weights,
                              std::span<const uint32_t> candidates) {
    require(lights.size() == views.size() && (weights.empty() || weights.size() == lights.size()), "sample subset: ",
            lights.size(), " lights, ", views.size(), " views and ", weights.size(), " weights");
    SampleSubset s;
    auto add = [&](uint32_t i) {
        const float w = weights.empty() ? 1.0f : weights[i];
        if (!(w > 0)) return;
        s.index.push_back(i);
        s.lights.push_back(lights[i]);
        s.views.push_back(views[i]);
        s.weights.push_back(w);
        s.weight_sum += double(w);
    };
    if (candidates.empty()) {
        for (uint32_t i = 0; i < lights.size(); ++i) add(i);
    } else {
        for (uint32_t i : candidates) {
            require(i < lights.size(), "sample subset: sample ", i, " of ", lights.size());
            add(i);
        }
    }
    s.all = s.index.size() == lights.size();
    if (std::all_of(s.weights.begin(), s.weights.end(), [](float w) { return w == 1.0f; }))
        s.weights.clear();  // unweighted: the kernels skip the weights
    return s;
}

std::vector<uint32_t> random_samples(const SampleSubset& from, double fraction, uint64_t seed) {
    std::vector<uint32_t> chosen = from.index;
    if (fraction >= 1 || chosen.empty()) return chosen;
    const std::size_t n = std::max<std::size_t>(1, std::size_t(std::lround(fraction * double(chosen.size()))));
    // Partial Fisher-Yates with splitmix64: std::shuffle's and the distributions' results differ
    // between standard libraries, this does not.
    uint64_t state = seed;
    auto next = [&] {
        uint64_t z = (state += 0x9e3779b97f4a7c15ull);
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
        return z ^ (z >> 31);
    };
    for (std::size_t i = 0; i < n; ++i) std::swap(chosen[i], chosen[i + std::size_t(next() % (chosen.size() - i))]);
    chosen.resize(n);
    std::sort(chosen.begin(), chosen.end());
    return chosen;
}

std::pair<SampleSubset, SampleSubset> split_holdout(std::span<const Vec3> lights, std::span<const Vec3> views,
                                                    std::span<const float> weights, double holdout_fraction,
                                                    uint64_t seed) {
    require(holdout_fraction >= 0 && holdout_fraction < 1, "the held-out fraction must lie in [0, 1), got ", holdout_fraction);
    SampleSubset everything = weighted_samples(lights, views, weights);
    if (holdout_fraction == 0) return {std::move(everything), SampleSubset{}};
    const std::vector<uint32_t> held = random_samples(everything, holdout_fraction, seed);
    std::vector<uint32_t> kept;
    std::set_difference(everything.index.begin(), everything.index.end(), held.begin(), held.end(), std::back_inserter(kept));
    require(!kept.empty(), "holding out ", holdout_fraction, " of ", everything.size(), " samples leaves none to fit");
    return {weighted_samples(lights, views, weights, kept), weighted_samples(lights, views, weights, held)};
}

std::vector<std::byte> SampleSubset::compact(std::span<const std::byte> data, std::size_t texels, std::size_t samples,
                                             std::size_t value_bytes) const {
    const std::size_t in_texel = samples * 3 * value_bytes, out_texel = index.size() * 3 * value_bytes;
    require(data.size() == texels * in_texel, "sample subset: ", data.size(), " bytes for ", texels, " texels of ", samples,
            " samples");
    std::vector<std::byte> out(texels * out_texel);
    const std::size_t v = 3 * value_bytes;
    for (std::size_t t = 0; t < texels; ++t)
        for (std::size_t k = 0; k < index.size(); ++k)
            std::memcpy(&out[t * out_texel + k * v], &data[t * in_texel + std::size_t{index[k]} * v], v);
    return out;
}

}  // namespace btf
