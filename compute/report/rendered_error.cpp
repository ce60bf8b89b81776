#include "report/rendered_error.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <unordered_map>

#include <glm/common.hpp>

#include "base/error.h"

namespace btf {
namespace {

// The sub-texel offsets of a block's points (texel units from its first texel's centre).
constexpr double kOffsets[] = {0.25, 0.75};

double sq(double x) { return x * x; }

// One texel's data and clamped model values on the chosen pairs (pairs x 3), computed on first use.
struct TexelValues {
    std::vector<float> data, model;
};

class LevelCache {
public:
    LevelCache(const LevelStore& store, const ModelFile& model, std::size_t model_level, std::span<const std::size_t> pairs)
        : store_(&store), model_(&model), level_(model_level), pairs_(pairs), buffer_(store.values_per_texel()) {}

    const TexelValues& at(uint32_t x, uint32_t y) {
        const ModelLevel& l = model_->levels[level_];
        auto [it, inserted] = cache_.try_emplace(std::size_t{y} * l.width + x);
        if (inserted) {
            store_->read_texel(model_->first_level + level_, x, y, buffer_);
            const PlaneModel m(model_->shape, texel_planes(*model_, level_, x, y));
            it->second.data.resize(pairs_.size() * 3);
            it->second.model.resize(pairs_.size() * 3);
            for (std::size_t p = 0; p < pairs_.size(); ++p) {
                const std::size_t s = pairs_[p];
                const Vec3 v = glm::max(m(store_->sample_lights()[s], store_->sample_views()[s]), Vec3(0.0));
                for (std::size_t c = 0; c < 3; ++c) {
                    it->second.data[p * 3 + c] = buffer_[s * 3 + c];
                    it->second.model[p * 3 + c] = float(v[glm::length_t(c)]);
                }
            }
        }
        return it->second;
    }
    void clear() { cache_.clear(); }

private:
    const LevelStore* store_;
    const ModelFile* model_;
    std::size_t level_;
    std::span<const std::size_t> pairs_;
    std::vector<float> buffer_;
    std::unordered_map<std::size_t, TexelValues> cache_;
};

// Squared-error sums, per block and over interior and wrap blocks.
struct ErrorSums {
    std::vector<double> block;  // per block
    double interior = 0, wrap = 0;
    std::size_t interior_count = 0, wrap_count = 0;  // values (points x pairs x channels)

    FilteredError finish(std::size_t values_per_block) const {
        FilteredError e;
        const double total = interior + wrap;
        const std::size_t count = interior_count + wrap_count;
        e.rms = count ? std::sqrt(total / double(count)) : 0;
        e.interior_rms = interior_count ? std::sqrt(interior / double(interior_count)) : 0;
        e.wrap_rms = wrap_count ? std::sqrt(wrap / double(wrap_count)) : 0;
        std::vector<double> rms(block.size());
        for (std::size_t b = 0; b < block.size(); ++b) rms[b] = std::sqrt(block[b] / double(values_per_block));
        if (!rms.empty()) {
            std::nth_element(rms.begin(), rms.begin() + std::ptrdiff_t(rms.size() / 2), rms.end());
            e.median_block = rms[rms.size() / 2];
            e.worst_block = *std::max_element(rms.begin(), rms.end());
        }
        return e;
    }
};

struct Block {
    uint32_t x, y;
    bool wrap;
};

// Every wrap block, then interior blocks at random, at most max_blocks in all (all of them where
// the level has fewer).
std::vector<Block> choose_blocks(uint32_t width, uint32_t height, std::size_t max_blocks, uint64_t seed) {
    std::vector<Block> wrap, interior;
    for (uint32_t y = 0; y < height; ++y)
        for (uint32_t x = 0; x < width; ++x) {
            const bool w = (x + 1 == width && width > 1) || (y + 1 == height && height > 1);
            (w ? wrap : interior).push_back({x, y, w});
        }
    std::mt19937_64 rng(seed);
    auto take = [&](std::vector<Block>& from, std::size_t n, std::vector<Block>& into) {
        if (from.size() > n) std::shuffle(from.begin(), from.end(), rng), from.resize(n);
        into.insert(into.end(), from.begin(), from.end());
    };
    std::vector<Block> chosen;
    take(wrap, max_blocks, chosen);
    take(interior, max_blocks - chosen.size(), chosen);
    return chosen;
}

}  // namespace

std::vector<LevelRenderedError> rendered_error(const LevelStore& store, const ModelFile& model,
                                               const RenderedErrorOptions& options) {
    require(store.channels() == 3, "the rendered error needs RGB data, the store has ", store.channels(), " channels");
    require(options.pairs >= 1 && options.max_blocks >= 1, "the rendered error needs at least one pair and one block");
    for (std::size_t i = 0; i < model.levels.size(); ++i) {
        const std::size_t s = model.first_level + i;
        require(s < store.level_count(), "model level ", i, " is store level ", s, ", which the store (", store.level_count(),
                " levels) does not have");
        const LevelSize size = store.level_size(s);
        require(size.width == model.levels[i].width && size.height == model.levels[i].height, "model level ", i, " is ",
                model.levels[i].width, "x", model.levels[i].height, " but store level ", s, " is ", size.width, "x", size.height);
    }
    // The direction pairs: a random subset, in the store's order.
    std::vector<std::size_t> pairs(store.sample_count());
    std::iota(pairs.begin(), pairs.end(), std::size_t{0});
    if (pairs.size() > options.pairs) {
        std::mt19937_64 rng(options.seed);
        std::shuffle(pairs.begin(), pairs.end(), rng);
        pairs.resize(options.pairs);
        std::sort(pairs.begin(), pairs.end());
    }
    const std::size_t P = pairs.size(), values_per_point = P * 3, points = std::size(kOffsets) * std::size(kOffsets);

    std::vector<LevelCache> caches;
    for (std::size_t i = 0; i < model.levels.size(); ++i) caches.emplace_back(store, model, i, pairs);

    std::vector<LevelRenderedError> result;
    std::vector<double> filtered_data(values_per_point), parameter_model(values_per_point), texel_model(values_per_point);
    const std::size_t measured = options.levels == 0 ? model.levels.size() : std::min(options.levels, model.levels.size());
    for (std::size_t level = 0; level < measured; ++level) {
        const ModelLevel& l = model.levels[level];
        LevelRenderedError r;
        r.model_level = level, r.store_level = model.first_level + level;
        r.width = l.width, r.height = l.height, r.pairs = P;
        const std::vector<Block> blocks = choose_blocks(l.width, l.height, options.max_blocks, options.seed + level);
        r.blocks = blocks.size();
        const bool has_coarser = level + 1 < model.levels.size();
        // [kind][filter]: kind 0 between texels, 1 between levels; filter 2: the texels filter's one frame.
        ErrorSums sums[2][3];
        for (auto& kind : sums)
            for (ErrorSums& s : kind) s.block.assign(blocks.size(), 0.0);
        double centre_sse = 0;
        // The blocks' own texels at their centres (all four), inside and across the edge: what the seam
        // ratio divides by, so that an edge whose texels are harder to fit is not taken for a seam.
        double own_sse[2] = {0, 0};
        std::size_t own_count[2] = {0, 0};
        for (std::size_t b = 0; b < blocks.size(); ++b) {
            const Block& block = blocks[b];
            r.wrap_blocks += block.wrap;
            const TexelValues& centre = caches[level].at(block.x, block.y);
            for (std::size_t i = 0; i < values_per_point; ++i) centre_sse += sq(double(centre.model[i]) - double(centre.data[i]));
            for (uint32_t dy = 0; dy < 2; ++dy)
                for (uint32_t dx = 0; dx < 2; ++dx) {
                    const TexelValues& own = caches[level].at((block.x + dx) % l.width, (block.y + dy) % l.height);
                    for (std::size_t i = 0; i < values_per_point; ++i) own_sse[block.wrap] += sq(double(own.model[i]) - double(own.data[i]));
                    own_count[block.wrap] += values_per_point;
                }
            for (int kind = 0; kind < (has_coarser ? 2 : 1); ++kind)
                for (double oy : kOffsets)
                    for (double ox : kOffsets) {
                        const double u = (block.x + 0.5 + ox) / l.width, v = (block.y + 0.5 + oy) / l.height;
                        const std::vector<SamplerTap> taps = sampler_taps(model, u, v, double(level) + 0.5 * kind);
                        std::fill(filtered_data.begin(), filtered_data.end(), 0.0);
                        std::fill(texel_model.begin(), texel_model.end(), 0.0);
                        for (const SamplerTap& t : taps) {
                            const TexelValues& tv = caches[t.level].at(t.x, t.y);
                            for (std::size_t i = 0; i < values_per_point; ++i) {
                                filtered_data[i] += t.weight * double(tv.data[i]);
                                texel_model[i] += t.weight * double(tv.model[i]);
                            }
                        }
                        // One progressive frame's expected squared error: each tap's, weighed by its probability.
                        double one_frame_sse = 0;
                        for (const SamplerTap& t : taps) {
                            const TexelValues& tv = caches[t.level].at(t.x, t.y);
                            double sse = 0;
                            for (std::size_t i = 0; i < values_per_point; ++i) sse += sq(double(tv.model[i]) - filtered_data[i]);
                            one_frame_sse += t.weight * sse;
                        }
                        auto add = [&](ErrorSums& s, double sse) {
                            s.block[b] += sse;
                            (block.wrap ? s.wrap : s.interior) += sse;
                            (block.wrap ? s.wrap_count : s.interior_count) += values_per_point;
                        };
                        add(sums[kind][2], one_frame_sse);
                        const PlaneModel blended(model.shape, blended_planes(model, taps));
                        for (std::size_t p = 0; p < P; ++p) {
                            const Vec3 m = glm::max(blended(store.sample_lights()[pairs[p]], store.sample_views()[pairs[p]]), Vec3(0.0));
                            for (std::size_t c = 0; c < 3; ++c) parameter_model[p * 3 + c] = m[glm::length_t(c)];
                        }
                        for (ModelFilter f : kModelFilters) {
                            const std::vector<double>& m = f == ModelFilter::parameters ? parameter_model : texel_model;
                            double sse = 0;
                            for (std::size_t i = 0; i < values_per_point; ++i) sse += sq(m[i] - filtered_data[i]);
                            add(sums[kind][std::size_t(f)], sse);
                        }
                    }
        }
        r.centre_rms = std::sqrt(centre_sse / double(blocks.size() * values_per_point));
        const double own_interior = own_count[0] ? std::sqrt(own_sse[0] / double(own_count[0])) : 0,
                     own_wrap = own_count[1] ? std::sqrt(own_sse[1] / double(own_count[1])) : 0;
        auto finish = [&](const ErrorSums& s) {
            FilteredError e = s.finish(points * values_per_point);
            if (e.interior_rms > 0 && own_wrap > 0 && own_interior > 0 && r.wrap_blocks > 0)
                e.seam = (e.wrap_rms / own_wrap) / (e.interior_rms / own_interior);
            return e;
        };
        for (ModelFilter f : kModelFilters) r.between_texels[std::size_t(f)] = finish(sums[0][std::size_t(f)]);
        r.one_frame_between_texels = finish(sums[0][2]);
        if (has_coarser) {
            r.between_levels.emplace();
            for (ModelFilter f : kModelFilters) (*r.between_levels)[std::size_t(f)] = finish(sums[1][std::size_t(f)]);
            r.one_frame_between_levels = finish(sums[1][2]);
        }
        result.push_back(r);
        caches[level].clear();  // only this level reads its texels (the finer one is done)
    }
    return result;
}

ModelFilter recommended_filter(const std::vector<LevelRenderedError>& levels) {
    if (levels.empty()) return ModelFilter::texels;
    const LevelRenderedError& finest = levels.front();
    auto within = [](const std::array<FilteredError, 2>& e) {
        const FilteredError& p = e[std::size_t(ModelFilter::parameters)];
        const FilteredError& t = e[std::size_t(ModelFilter::texels)];
        return p.rms <= kParameterFilterTolerance * t.rms && p.worst_block <= 3 * p.median_block;
    };
    const bool ok = within(finest.between_texels) && (!finest.between_levels || within(*finest.between_levels));
    return ok ? ModelFilter::parameters : ModelFilter::texels;
}

nlohmann::json rendered_error_json(const std::vector<LevelRenderedError>& levels) {
    auto one = [](const FilteredError& x) {
        return nlohmann::json{{"rms", x.rms},           {"interior_rms", x.interior_rms}, {"wrap_rms", x.wrap_rms},
                              {"seam", x.seam},         {"median_block", x.median_block}, {"worst_block", x.worst_block}};
    };
    auto filtered = [&](const std::array<FilteredError, 2>& e, const FilteredError& one_frame) {
        nlohmann::json j = nlohmann::json::object();
        for (ModelFilter f : kModelFilters) j[std::string(model_filter_name(f))] = one(e[std::size_t(f)]);
        j["texels_one_frame"] = one(one_frame);
        return j;
    };
    nlohmann::json out = nlohmann::json::array();
    for (const LevelRenderedError& r : levels)
        out.push_back({{"level", r.store_level},
                       {"size", {r.width, r.height}},
                       {"blocks", r.blocks},
                       {"wrap_blocks", r.wrap_blocks},
                       {"pairs", r.pairs},
                       {"centre_rms", r.centre_rms},
                       {"between_texels", filtered(r.between_texels, r.one_frame_between_texels)},
                       {"between_levels", r.between_levels ? filtered(*r.between_levels, *r.one_frame_between_levels)
                                                           : nlohmann::json()}});
    return out;
}

}  // namespace btf
