// The renderer's filtering twin (model_filter.h) and the rendered error (rendered_error.h): the
// plane evaluator against srbf_predict, the sampler's taps, the rendered error against a brute-force
// evaluation point by point, and the case that motivates it: two texels with the same lobes in
// another order, where parameter filtering is wrong and texel filtering right.
#include <algorithm>
#include <functional>
#include <optional>
#include <cmath>
#include <tuple>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "base/error.h"
#include "data/dataset.h"
#include "model/model_filter.h"
#include "model/srbf_model.h"
#include "report/rendered_error.h"
#include "test_support.h"

namespace btf {
namespace {
using test::error_of;

// Random but valid parameters: the default start with every variable perturbed.
std::vector<double> random_params(const ModelShape& shape, std::size_t texels, uint32_t seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> noise(0.0, 0.6);
    std::uniform_real_distribution<double> amplitude(-0.1, 0.4);
    const std::vector<double> start = default_params(shape);
    std::vector<double> params;
    for (std::size_t t = 0; t < texels; ++t) {
        std::vector<double> p = start;
        for (double& v : p) v += noise(rng);
        for (uint32_t j = 0; j < shape.lobes; ++j)
            for (int c = 0; c < 3; ++c) p[shape.lobe_offset(j) + c] = amplitude(rng);
        params.insert(params.end(), p.begin(), p.end());
    }
    return params;
}

// A model with random texels at the store's levels from `first` down.
ModelFile random_model(const ModelShape& shape, const LevelStore& store, std::size_t first, uint32_t seed) {
    ModelFile m;
    m.shape = shape;
    m.first_level = uint32_t(first);
    for (std::size_t level = first; level < store.level_count(); ++level) {
        const LevelSize size = store.level_size(level);
        ModelLevel l;
        l.width = size.width, l.height = size.height;
        l.planes = params_to_planes(shape, random_params(shape, size.texel_count(), seed + uint32_t(level)), size.texel_count());
        m.levels.push_back(std::move(l));
    }
    return m;
}

TEST(PlaneModel, EqualsSrbfPredictOfTheSameTexel) {
    const Vec3 lights[] = {direction_from_angles({30, 60}), direction_from_angles({75, 0}), {0, 0, 1}};
    const Vec3 views[] = {direction_from_angles({45, 200}), direction_from_angles({75, 180}), {0, 0, 1}};
    for (Reparam r : {Reparam::optimal, Reparam::halfway, Reparam::mirror})
        for (uint32_t K : {1u, 3u, 4u}) {
            const ModelShape shape{7, K, r};
            const std::vector<double> params = random_params(shape, 1, 11 + K);
            const std::vector<float> planes = params_to_planes(shape, params, 1);
            // The planes' own values, as a renderer reads them, and the parameters they stand for.
            const std::vector<double> plane_values(planes.begin(), planes.end());
            const std::vector<double> from_planes = planes_to_params(shape, planes, 1);
            const PlaneModel model(shape, plane_values);
            for (std::size_t s = 0; s < std::size(lights); ++s) {
                const Vec3 v = model(lights[s], views[s]);
                const auto ref = srbf_predict(shape, from_planes.data(), lights[s], views[s]);
                for (int c = 0; c < 3; ++c)
                    EXPECT_NEAR(v[c], ref[std::size_t(c)], 1e-6 * (1 + std::abs(ref[std::size_t(c)])))
                        << shape.describe() << " sample " << s << " channel " << c;
            }
        }
}

ModelFile grid_model(uint32_t width, uint32_t height, uint32_t levels) {
    ModelFile m;
    m.shape = {1, 1, Reparam::halfway};
    for (uint32_t l = 0; l < levels; ++l) {
        ModelLevel level;
        level.width = std::max(1u, width >> l), level.height = std::max(1u, height >> l);
        level.planes.assign(model_plane_count(m.shape) * level.width * level.height * 4, 0.0f);
        m.levels.push_back(level);
    }
    return m;
}

double weight_sum(const std::vector<SamplerTap>& taps) {
    double sum = 0;
    for (const SamplerTap& t : taps) sum += t.weight;
    return sum;
}

TEST(SamplerTaps, AreTheSamplersBilinearAndTrilinearWeightsWithRepeat) {
    const ModelFile m = grid_model(4, 4, 3);  // 4x4, 2x2, 1x1
    // A texel centre: one tap.
    auto taps = sampler_taps(m, 1.5 / 4, 2.5 / 4, 0);
    ASSERT_EQ(taps.size(), 1u);
    EXPECT_EQ(taps[0].x, 1u);
    EXPECT_EQ(taps[0].y, 2u);
    EXPECT_DOUBLE_EQ(taps[0].weight, 1.0);
    // A block's centre: four taps of a quarter.
    taps = sampler_taps(m, 2.0 / 4, 1.0 / 4, 0);
    ASSERT_EQ(taps.size(), 4u);
    for (const SamplerTap& t : taps) {
        EXPECT_DOUBLE_EQ(t.weight, 0.25);
        EXPECT_TRUE(t.x == 1 || t.x == 2);
        EXPECT_TRUE(t.y == 0 || t.y == 1);
    }
    // Across the edge: the last column blends with the first (REPEAT), also below 0 and above 1.
    for (double u : {0.0, 1.0, -1.0, 3.0}) {
        taps = sampler_taps(m, u, 0.5 / 4, 0);
        ASSERT_EQ(taps.size(), 2u) << u;
        EXPECT_EQ(std::min(taps[0].x, taps[1].x), 0u);
        EXPECT_EQ(std::max(taps[0].x, taps[1].x), 3u);
        EXPECT_DOUBLE_EQ(taps[0].weight, 0.5);
    }
    // Between levels: half of each, the coarser level's own bilinear taps.
    taps = sampler_taps(m, 0.3, 0.6, 0.5);
    EXPECT_NEAR(weight_sum(taps), 1.0, 1e-12);
    double coarse = 0;
    for (const SamplerTap& t : taps) coarse += t.level == 1 ? t.weight : 0;
    EXPECT_NEAR(coarse, 0.5, 1e-12);
    // LOD clamped to the model's levels.
    taps = sampler_taps(m, 0.3, 0.6, 7.2);
    EXPECT_NEAR(weight_sum(taps), 1.0, 1e-12);
    for (const SamplerTap& t : taps) EXPECT_EQ(t.level, 2u);
    taps = sampler_taps(m, 0.3, 0.6, -3);
    for (const SamplerTap& t : taps) EXPECT_EQ(t.level, 0u);
    EXPECT_NE(error_of([&] { sampler_taps(m, std::nan(""), 0, 0); }), "(no btf::Error thrown)");
}

// Progressive sampling's twin: over N frames of one pixel's numbers, each tap is chosen in proportion
// to its weight (within a few / N: a low-discrepancy sequence, not N random draws), the choices lie in
// the sampler's taps, and neighbouring pixels' numbers differ (each its own rotation).
TEST(StochasticTap, ChoosesEachTapInProportionToItsWeight) {
    const ModelFile m = grid_model(4, 4, 3);  // 4x4, 2x2, 1x1
    const uint32_t frames = 1024;
    for (const auto& [u, v, lod] : {std::tuple{0.3, 0.6, 0.5}, std::tuple{0.01, 0.9, 0.25}, std::tuple{0.55, 0.2, 0.0},
                                    std::tuple{0.9, 0.1, 1.7}}) {
        const std::vector<SamplerTap> taps = sampler_taps(m, u, v, lod);
        for (uint32_t pixel : {0u, 7u, 1234u}) {
            std::vector<double> chosen(taps.size(), 0.0);
            for (uint32_t f = 0; f < frames; ++f) {
                const TapNumbers n = progressive_tap_numbers(pixel, 3 * pixel + 1, f);
                for (double x : n) ASSERT_TRUE(x >= 0 && x < 1);
                const SamplerTap t = stochastic_tap(m, u, v, lod, n);
                const auto it = std::find_if(taps.begin(), taps.end(),
                                             [&](const SamplerTap& s) { return s.level == t.level && s.x == t.x && s.y == t.y; });
                ASSERT_NE(it, taps.end()) << "a tap the sampler does not read: level " << t.level << " (" << t.x << ", " << t.y << ")";
                chosen[std::size_t(it - taps.begin())] += 1.0 / frames;
            }
            // A level smaller than the footprint repeats a texel among the taps: each counts under its first.
            std::vector<double> weight(taps.size(), 0.0);
            for (const SamplerTap& s : taps) {
                const auto first = std::find_if(taps.begin(), taps.end(),
                                                [&](const SamplerTap& o) { return o.level == s.level && o.x == s.x && o.y == s.y; });
                weight[std::size_t(first - taps.begin())] += s.weight;
            }
            for (std::size_t i = 0; i < taps.size(); ++i)
                EXPECT_NEAR(chosen[i], weight[i], 8.0 / frames) << "(" << u << ", " << v << ") LOD " << lod << " tap " << i;
        }
    }
    EXPECT_NE(progressive_tap_numbers(10, 10, 0), progressive_tap_numbers(11, 10, 0));
    EXPECT_NE(progressive_tap_numbers(10, 10, 0), progressive_tap_numbers(10, 10, 1));
    // At a texel centre of one level there is one tap, whatever the numbers.
    const SamplerTap centre = stochastic_tap(m, 1.5 / 4, 2.5 / 4, 0, {0.999, 0.999, 0.999});
    EXPECT_EQ(centre.x, 1u);
    EXPECT_EQ(centre.y, 2u);
    EXPECT_EQ(centre.level, 0u);
}

// Two texels of one row with the same lobes, the second's in reverse order: the same appearance.
ModelFile permuted_pair() {
    const ModelShape shape{4, 3, Reparam::optimal};
    std::vector<double> params = random_params(shape, 1, 5);
    for (uint32_t j = 0; j < shape.lobes; ++j) params[shape.lobe_offset(j)] = 0.2 + 0.1 * j;  // visible lobes
    std::vector<double> both = params;
    both.resize(2 * params.size());
    std::copy_n(params.begin(), shape.modes, both.begin() + std::ptrdiff_t(params.size()));
    for (uint32_t j = 0; j < shape.lobes; ++j)
        std::copy_n(params.begin() + std::ptrdiff_t(shape.lobe_offset(shape.lobes - 1 - j)), SRBF_LOBE_STRIDE(shape.modes),
                    both.begin() + std::ptrdiff_t(params.size() + shape.lobe_offset(j)));
    ModelFile m;
    m.shape = shape;
    ModelLevel l;
    l.width = 2, l.height = 1;
    l.planes = params_to_planes(shape, both, 2);
    m.levels.push_back(l);
    return m;
}

TEST(ModelFilter, PermutedLobesAreWrongWithParameterFilteringAndRightWithTexels) {
    const ModelFile m = permuted_pair();
    const Vec3 wi = direction_from_angles({30, 60}), wo = direction_from_angles({20, 250});
    const PlaneModel first(m.shape, texel_planes(m, 0, 0, 0)), second(m.shape, texel_planes(m, 0, 1, 0));
    const Vec3 a = first(wi, wo), b = second(wi, wo);
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(a[c], b[c], 1e-6) << "the two texels must look the same";
    // Halfway between their centres.
    const Vec3 texels = filtered_model_value(m, ModelFilter::texels, 0.5, 0.5, 0, wi, wo);
    const Vec3 parameters = filtered_model_value(m, ModelFilter::parameters, 0.5, 0.5, 0, wi, wo);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(texels[c], std::max(a[c], 0.0), 1e-6);
    EXPECT_GT(glm::length(parameters - texels), 0.05 * glm::length(texels))
        << "blended parameters of permuted lobes should describe something else";
}

// rendered_error against the definition, point by point with filtered_model_value, on every pair
// and block of a small synthetic store with a random model.
TEST(RenderedError, EqualsABruteForceEvaluation) {
    test::SyntheticFit data("bumps", 8, 9);
    const LevelStore& store = *data.store;
    const ModelShape shape{3, 2, Reparam::optimal};
    const ModelFile model = random_model(shape, store, 1, 21);  // store levels 1.. (4x4, 2x2, 1x1)
    RenderedErrorOptions options;
    options.pairs = store.sample_count();
    options.max_blocks = 1000;
    const std::vector<LevelRenderedError> result = rendered_error(store, model, options);
    ASSERT_EQ(result.size(), model.levels.size());

    const std::size_t S = store.sample_count();
    auto data_at = [&](std::size_t level, uint32_t x, uint32_t y) {
        std::vector<float> v(store.values_per_texel());
        store.read_texel(model.first_level + level, x, y, v);
        return v;
    };
    for (std::size_t level = 0; level < model.levels.size(); ++level) {
        const ModelLevel& l = model.levels[level];
        const LevelRenderedError& r = result[level];
        EXPECT_EQ(r.store_level, model.first_level + level);
        EXPECT_EQ(r.blocks, std::size_t{l.width} * l.height);
        EXPECT_EQ(r.pairs, S);
        const std::size_t wraps = l.width * l.height > 1 ? l.width + l.height - 1 : 0;
        EXPECT_EQ(r.wrap_blocks, wraps);
        double centre = 0, sum[2][2] = {}, worst[2][2] = {}, one_frame[2] = {};
        double texels_sse[2][2] = {}, own_sse[2] = {};  // [wrap][filter] between texels; [wrap] own texels
        auto texel_sse = [&](uint32_t x, uint32_t y) {
            const std::vector<float> d = data_at(level, x, y);
            const PlaneModel texel(shape, texel_planes(model, level, x, y));
            double e = 0;
            for (std::size_t s = 0; s < S; ++s) {
                const Vec3 v = glm::max(texel(store.sample_lights()[s], store.sample_views()[s]), Vec3(0.0));
                for (int c = 0; c < 3; ++c) e += std::pow(v[c] - d[s * 3 + c], 2);
            }
            return e;
        };
        for (uint32_t y = 0; y < l.height; ++y)
            for (uint32_t x = 0; x < l.width; ++x) {
                const std::vector<float> d = data_at(level, x, y);
                const PlaneModel texel(shape, texel_planes(model, level, x, y));
                for (std::size_t s = 0; s < S; ++s) {
                    const Vec3 v = glm::max(texel(store.sample_lights()[s], store.sample_views()[s]), Vec3(0.0));
                    for (int c = 0; c < 3; ++c) centre += std::pow(v[c] - d[s * 3 + c], 2);
                }
                const bool wrap = (x + 1 == l.width && l.width > 1) || (y + 1 == l.height && l.height > 1);
                for (uint32_t dy = 0; dy < 2; ++dy)
                    for (uint32_t dx = 0; dx < 2; ++dx) own_sse[wrap] += texel_sse((x + dx) % l.width, (y + dy) % l.height);
                for (int kind = 0; kind < (level + 1 < model.levels.size() ? 2 : 1); ++kind) {
                    double block[2] = {};
                    for (double oy : {0.25, 0.75})
                        for (double ox : {0.25, 0.75}) {
                            const double u = (x + 0.5 + ox) / l.width, v = (y + 0.5 + oy) / l.height, lod = level + 0.5 * kind;
                            std::vector<double> filtered(S * 3, 0.0);
                            for (const SamplerTap& t : sampler_taps(model, u, v, lod)) {
                                const std::vector<float> td = data_at(t.level, t.x, t.y);
                                for (std::size_t i = 0; i < S * 3; ++i) filtered[i] += t.weight * td[i];
                            }
                            for (ModelFilter f : kModelFilters)
                                for (std::size_t s = 0; s < S; ++s) {
                                    const Vec3 m = filtered_model_value(model, f, u, v, lod, store.sample_lights()[s],
                                                                        store.sample_views()[s]);
                                    for (int c = 0; c < 3; ++c) block[int(f)] += std::pow(m[c] - filtered[s * 3 + c], 2);
                                }
                            // One progressive frame, as the viewer draws it: the mean over 256 frames of the
                            // tap each frame chooses (stochastic_tap), each tap's error evaluated once.
                            constexpr uint32_t kFrames = 256;
                            std::vector<std::pair<SamplerTap, uint32_t>> chosen;
                            for (uint32_t frame = 0; frame < kFrames; ++frame) {
                                const SamplerTap t = stochastic_tap(model, u, v, lod, progressive_tap_numbers(x * 2 + 1, y * 3 + 2, frame));
                                auto it = std::find_if(chosen.begin(), chosen.end(), [&](const auto& c) {
                                    return c.first.level == t.level && c.first.x == t.x && c.first.y == t.y;
                                });
                                if (it == chosen.end()) chosen.push_back({t, 1});
                                else ++it->second;
                            }
                            for (const auto& [t, count] : chosen) {
                                const PlaneModel tap(shape, texel_planes(model, t.level, t.x, t.y));
                                double e = 0;
                                for (std::size_t s = 0; s < S; ++s) {
                                    const Vec3 m = glm::max(tap(store.sample_lights()[s], store.sample_views()[s]), Vec3(0.0));
                                    for (int c = 0; c < 3; ++c) e += std::pow(m[c] - filtered[s * 3 + c], 2);
                                }
                                one_frame[kind] += e * count / kFrames;
                            }
                        }
                    for (int f = 0; f < 2; ++f) {
                        if (kind == 0) texels_sse[wrap][f] += block[f];
                        sum[kind][f] += block[f];
                        worst[kind][f] = std::max(worst[kind][f], std::sqrt(block[f] / (4.0 * S * 3)));
                    }
                }
            }
        const double n = double(l.width) * l.height * S * 3;
        EXPECT_NEAR(r.centre_rms, std::sqrt(centre / n), 1e-6 * r.centre_rms) << "level " << level;
        // The expectation over taps against 256 frames' choices: within the sequence's few / 256.
        EXPECT_NEAR(r.one_frame_between_texels.rms, std::sqrt(one_frame[0] / (4 * n)), 0.03 * r.one_frame_between_texels.rms)
            << "level " << level;
        EXPECT_GE(r.one_frame_between_texels.rms, r.between_texels[std::size_t(ModelFilter::texels)].rms) << "level " << level;
        if (r.one_frame_between_levels) {
            EXPECT_NEAR(r.one_frame_between_levels->rms, std::sqrt(one_frame[1] / (4 * n)), 0.03 * r.one_frame_between_levels->rms)
                << "level " << level;
        }
        for (ModelFilter f : kModelFilters) {
            const int i = int(f);
            const FilteredError& t = r.between_texels[std::size_t(i)];
            EXPECT_NEAR(t.rms, std::sqrt(sum[0][i] / (4 * n)), 1e-6 * t.rms) << "level " << level << " " << model_filter_name(f);
            EXPECT_NEAR(t.worst_block, worst[0][i], 1e-6 * t.worst_block);
            EXPECT_LE(t.median_block, t.worst_block);
            // Both kinds of block have 4 points and 4 own texels each: the counts cancel in the ratio.
            if (r.wrap_blocks > 0 && r.wrap_blocks < r.blocks)
                EXPECT_NEAR(t.seam, std::sqrt(texels_sse[1][i] / own_sse[1]) / std::sqrt(texels_sse[0][i] / own_sse[0]), 1e-6 * t.seam)
                    << "level " << level;
            else
                EXPECT_EQ(t.seam, 0.0);
            if (level + 1 < model.levels.size()) {
                ASSERT_TRUE(r.between_levels.has_value());
                const FilteredError& b = (*r.between_levels)[std::size_t(i)];
                EXPECT_NEAR(b.rms, std::sqrt(sum[1][i] / (4 * n)), 1e-6 * b.rms) << "level " << level;
                EXPECT_NEAR(b.worst_block, worst[1][i], 1e-6 * b.worst_block);
            } else {
                EXPECT_FALSE(r.between_levels.has_value());
            }
        }
        // A random model is far from smooth: parameter filtering is worse than texel filtering.
        if (l.width > 1) {
            EXPECT_GT(r.between_texels[0].rms, r.between_texels[1].rms) << "level " << level;
        }
    }
}

// A one-level model of a stored dataset whose every texel is exactly `truth(x)` (one lobe, K = 1,
// halfway): the data is that model's values, written as float images under a few Bonn directions.
struct ExactData {
    test::TempDir dir;
    std::optional<LevelStore> store;
    ModelShape shape{1, 1, Reparam::halfway};
    static constexpr uint32_t width = 8, height = 4;
    explicit ExactData(const std::function<SrbfTexel(uint32_t x)>& truth) {
        const std::vector<Angles> bonn = bonn81_angles();
        std::vector<Angles> lights, views;
        for (std::size_t i = 0; i < bonn.size(); i += 4) lights.push_back(bonn[i]);
        for (std::size_t i = 0; i < bonn.size(); i += 9) views.push_back(bonn[i]);
        std::vector<PlaneModel> columns;
        for (uint32_t x = 0; x < width; ++x) {
            const std::vector<double> p = encode_params(shape, truth(x));
            const std::vector<float> planes = params_to_planes(shape, p, 1);
            columns.emplace_back(shape, std::vector<double>(planes.begin(), planes.end()));
        }
        test::write_bonn_dataset(dir / "data", lights, views, width, height, PixelFormat::float32,
                                 [&](uint32_t x, uint32_t, uint32_t c, std::size_t sample) {
                                     const Vec3 wi = direction_from_angles(lights[sample % lights.size()]);
                                     const Vec3 wo = direction_from_angles(views[sample / lights.size()]);
                                     return float(columns[x](wi, wo)[glm::length_t(c)]);
                                 });
        StoreOptions options;
        options.precision = Precision::fp32;
        store.emplace(LevelStore::build(Dataset::open(dir / "data"), dir / "store", options));
    }
    // The model: every texel `texel(x)`, level 0 only.
    ModelFile model(const std::function<SrbfTexel(uint32_t x)>& texel) const {
        ModelFile m;
        m.shape = shape;
        ModelLevel l;
        l.width = width, l.height = height;
        std::vector<double> params;
        for (uint32_t y = 0; y < height; ++y)
            for (uint32_t x = 0; x < width; ++x) {
                const std::vector<double> p = encode_params(shape, texel(x));
                params.insert(params.end(), p.begin(), p.end());
            }
        l.planes = params_to_planes(shape, params, std::size_t{width} * height);
        m.levels.push_back(std::move(l));
        return m;
    }
};

// One lobe with its centre at polar angle 25 degrees, azimuth `azimuth_deg`, and amplitude `scale`.
SrbfTexel one_lobe(double azimuth_deg, double scale) {
    SrbfTexel t;
    t.alpha[0] = start_alpha(Reparam::halfway, 0);
    SrbfLobe lobe;
    lobe.amplitude = Vec3(0.6, 0.5, 0.4) * scale;
    lobe.centre[0] = direction_from_angles({25, azimuth_deg});
    lobe.bandwidth[0] = 12;
    t.lobes.push_back(lobe);
    return t;
}

// The seam ratio tells a seam (the filter worse across the edge than inside) from an edge whose texels
// merely fit worse (which the raw wrap / interior ratio cannot).
TEST(RenderedError, SeamRatioSeparatesASeamFromAHardEdge) {
    {   // A uniform material whose last column is fitted 30% too bright, the rest 5%: a hard edge, no seam.
        const ExactData data([](uint32_t) { return one_lobe(40, 1.0); });
        const ModelFile model = data.model([](uint32_t x) { return one_lobe(40, x + 1 == ExactData::width ? 1.3 : 1.05); });
        const LevelRenderedError r = rendered_error(*data.store, model).front();
        for (ModelFilter f : kModelFilters) {
            const FilteredError& e = r.between_texels[std::size_t(f)];
            EXPECT_GT(e.wrap_rms / e.interior_rms, 1.4) << model_filter_name(f) << ": the edge's texels fit worse";
            EXPECT_LT(e.seam, 1.1) << model_filter_name(f) << ": raw " << e.wrap_rms / e.interior_rms;
            EXPECT_GT(e.seam, 0.6) << model_filter_name(f);
        }
    }
    {   // A lobe turning across the material (90 degrees over its width): neighbours inside are close,
        // the last column and the first are not. Fitted 5% too bright everywhere.
        auto turning = [](double scale) {
            return [scale](uint32_t x) { return one_lobe(90.0 * x / ExactData::width, scale); };
        };
        const ExactData data(turning(1.0));
        const LevelRenderedError r = rendered_error(*data.store, data.model(turning(1.05))).front();
        const FilteredError& parameters = r.between_texels[std::size_t(ModelFilter::parameters)];
        const FilteredError& texels = r.between_texels[std::size_t(ModelFilter::texels)];
        EXPECT_GT(parameters.seam, 2.0) << "blending lobes 79 degrees apart across the edge is a seam";
        EXPECT_NEAR(texels.seam, 1.0, 0.15) << "texel filtering blends the texels' own values: no seam";
        std::printf("hard edge / turning lobe: seam parameters %.3f, texels %.3f\n", parameters.seam, texels.seam);
    }
}

TEST(RenderedError, RecommendsParameterFilteringOnlyWhereItShowsNoMore) {
    auto level = [](double parameters, double texels, double worst_over_median, bool with_levels) {
        LevelRenderedError r;
        r.between_texels[std::size_t(ModelFilter::parameters)] = {parameters, 0, 0, 0.01, 0.01 * worst_over_median, 0};
        r.between_texels[std::size_t(ModelFilter::texels)] = {texels, 0, 0, 0.01, 0.015, 0};
        if (with_levels) r.between_levels = r.between_texels;
        return std::vector<LevelRenderedError>{r};
    };
    EXPECT_EQ(recommended_filter({}), ModelFilter::texels);
    EXPECT_EQ(recommended_filter(level(0.0300, 0.0300, 1.5, true)), ModelFilter::parameters);
    EXPECT_EQ(recommended_filter(level(0.0314, 0.0300, 1.5, false)), ModelFilter::parameters);  // within 5%
    EXPECT_EQ(recommended_filter(level(0.0320, 0.0300, 1.5, false)), ModelFilter::texels);      // 6.7% more
    EXPECT_EQ(recommended_filter(level(0.0290, 0.0300, 3.5, false)), ModelFilter::texels);      // a bad block
    auto between_levels_worse = level(0.0300, 0.0300, 1.5, true);
    (*between_levels_worse[0].between_levels)[std::size_t(ModelFilter::parameters)].rms = 0.04;
    EXPECT_EQ(recommended_filter(between_levels_worse), ModelFilter::texels);
    // Only the finest level counts.
    auto coarser_worse = level(0.0300, 0.0300, 1.5, false);
    coarser_worse.push_back(level(0.09, 0.03, 9, false)[0]);
    EXPECT_EQ(recommended_filter(coarser_worse), ModelFilter::parameters);
}

TEST(RenderedError, SubsamplesLargeLevelsKeepingEveryWrapBlock) {
    test::SyntheticFit data("weave", 16, 9);
    const LevelStore& store = *data.store;
    const ModelFile model = random_model({2, 1, Reparam::halfway}, store, 0, 3);
    RenderedErrorOptions options;
    options.pairs = 17;
    options.max_blocks = 40;
    const auto result = rendered_error(store, model, options);
    EXPECT_EQ(result[0].blocks, 40u);
    EXPECT_EQ(result[0].wrap_blocks, 31u);  // 16 + 16 - 1, all kept
    EXPECT_EQ(result[0].pairs, 17u);
    EXPECT_EQ(result[2].blocks, 16u);       // 4x4: all
    // Deterministic.
    const auto again = rendered_error(store, model, options);
    EXPECT_EQ(again[0].between_texels[0].rms, result[0].between_texels[0].rms);
    const nlohmann::json j = rendered_error_json(result);
    ASSERT_EQ(j.size(), result.size());
    EXPECT_EQ(j[0]["between_texels"]["texels"]["rms"].get<double>(), result[0].between_texels[1].rms);
    EXPECT_TRUE(j.back()["between_levels"].is_null());
}

TEST(RenderedError, RefusesAModelOfAnotherStore) {
    test::SyntheticFit data("weave", 8, 9);
    ModelFile model = random_model({2, 1, Reparam::halfway}, *data.store, 0, 3);
    model.levels[1].width = 3;
    EXPECT_NE(error_of([&] { rendered_error(*data.store, model); }).find("model level 1 is 3x4"), std::string::npos);
    model = random_model({2, 1, Reparam::halfway}, *data.store, 0, 3);
    model.first_level = 2;
    EXPECT_NE(error_of([&] { rendered_error(*data.store, model); }).find("but store level 2 is 2x2"), std::string::npos);
    model.levels.resize(1);
    model.first_level = 4;
    EXPECT_NE(error_of([&] { rendered_error(*data.store, model); }).find("does not have"), std::string::npos);
}

}  // namespace
}  // namespace btf
