#include "texture/texture_synthesis.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include <Eigen/Dense>
#include <nanoflann.hpp>

#include "base/error.h"
#include "base/parallel.h"
#include "model/model_filter.h"

namespace btf {
namespace {

using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic>;

// Projects rows (n x d, row-major) onto their `dims` principal components, fitted on at most 4096
// evenly spaced rows; returns n x dims, row-major. Fewer input dimensions than `dims`: zero-padded.
std::vector<float> principal_components(const std::vector<float>& rows, std::size_t n, std::size_t d, std::size_t dims) {
    const std::size_t step = std::max<std::size_t>(1, n / 4096);
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(d));
    std::size_t used = 0;
    for (std::size_t i = 0; i < n; i += step, ++used)
        for (std::size_t j = 0; j < d; ++j) mean[static_cast<Eigen::Index>(j)] += double(rows[i * d + j]);
    mean /= double(used);
    Matrix covariance = Matrix::Zero(static_cast<Eigen::Index>(d), static_cast<Eigen::Index>(d));
    Eigen::VectorXd centred(static_cast<Eigen::Index>(d));
    for (std::size_t i = 0; i < n; i += step) {
        for (std::size_t j = 0; j < d; ++j) centred[static_cast<Eigen::Index>(j)] = double(rows[i * d + j]) - mean[static_cast<Eigen::Index>(j)];
        covariance.noalias() += centred * centred.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Matrix> solver(covariance);  // eigenvalues ascending
    const std::size_t kept = std::min(d, dims);
    std::vector<float> out(n * dims, 0.0f);
    for (std::size_t i = 0; i < n; ++i) {
        for (std::size_t j = 0; j < d; ++j) centred[static_cast<Eigen::Index>(j)] = double(rows[i * d + j]) - mean[static_cast<Eigen::Index>(j)];
        for (std::size_t c = 0; c < kept; ++c) {
            const auto column = static_cast<Eigen::Index>(d - 1 - c);
            out[i * dims + c] = static_cast<float>(solver.eigenvectors().col(column).dot(centred));
        }
    }
    return out;
}

// Texel addressing of the exemplar: wrapped where it tiles, clamped where it does not (the
// correction's, kernels/texture_correction.h).
struct Addressing {
    int64_t width, height;
    bool periodic;
    // Whether texel u lies in texel t's own 5 x 5 (across the wrap where the exemplar tiles).
    bool within_window(std::size_t t, std::size_t u) const {
        int64_t dx = std::abs(int64_t(u) % width - int64_t(t) % width), dy = std::abs(int64_t(u) / width - int64_t(t) / width);
        if (periodic) dx = std::min<int64_t>(dx, width - dx), dy = std::min<int64_t>(dy, height - dy);
        return dx <= 2 && dy <= 2;
    }
    std::size_t index(int64_t x, int64_t y) const { return exemplar_texel_index(uint32_t(width), uint32_t(height), periodic, x, y); }
};

// The features blurred by a Gaussian of standard deviation sigma (separable; the exemplar's
// addressing at its edges): a level of the Gaussian stack.
std::vector<float> gaussian_blur(const std::vector<float>& in, const Addressing& at, std::size_t dims, double sigma) {
    if (sigma < 0.5) return in;
    const auto radius = static_cast<int64_t>(std::min<double>(std::ceil(2.5 * sigma), double(std::max(at.width, at.height))));
    std::vector<double> weights;
    double total = 0;
    for (int64_t i = -radius; i <= radius; ++i) total += weights.emplace_back(std::exp(-0.5 * double(i * i) / (sigma * sigma)));
    for (double& w : weights) w /= total;
    std::vector<float> pass(in.size()), out(in.size());
    for (int axis = 0; axis < 2; ++axis) {
        const std::vector<float>& src = axis == 0 ? in : pass;
        std::vector<float>& dst = axis == 0 ? pass : out;
        for (int64_t y = 0; y < at.height; ++y)
            for (int64_t x = 0; x < at.width; ++x)
                for (std::size_t d = 0; d < dims; ++d) {
                    double sum = 0;
                    for (int64_t i = -radius; i <= radius; ++i)
                        sum += weights[static_cast<std::size_t>(i + radius)] *
                               double(src[(axis == 0 ? at.index(x + i, y) : at.index(x, y + i)) * dims + d]);
                    dst[static_cast<std::size_t>(y * at.width + x) * dims + d] = static_cast<float>(sum);
                }
    }
    return out;
}

double squared_distance(const float* a, const float* b) {
    double sum = 0;
    for (uint32_t d = 0; d < kAppearanceDims; ++d) {
        const double diff = double(a[d]) - double(b[d]);
        sum += diff * diff;
    }
    return sum;
}

// The 8 neighbours, in the correction's order.
constexpr const auto& kNeighbours = kCorrectionNeighbours;

// The distance between the neighbourhood of exemplar texel (ux, uy) at spacing h and the
// appearance vectors `wanted` (8 of them).
double neighbourhood_distance(const std::vector<float>& appearance, const Addressing& at, int64_t ux, int64_t uy, int64_t h,
                              const std::array<const float*, 8>& wanted) {
    double sum = 0;
    for (std::size_t n = 0; n < 8; ++n)
        sum += squared_distance(wanted[n], &appearance[at.index(ux + h * kNeighbours[n][0], uy + h * kNeighbours[n][1]) * kAppearanceDims]);
    return sum;
}

// The appearance vectors as nanoflann's point cloud, for the k-coherence search.
struct AppearanceCloud {
    const std::vector<float>& vectors;
    std::size_t kdtree_get_point_count() const { return vectors.size() / kAppearanceDims; }
    float kdtree_get_pt(std::size_t i, std::size_t d) const { return vectors[i * kAppearanceDims + d]; }
    template <class Box>
    bool kdtree_get_bbox(Box&) const { return false; }
};
using AppearanceTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, AppearanceCloud>, AppearanceCloud,
                                                           int(kAppearanceDims), std::size_t>;

uint64_t mix(uint64_t z) {  // splitmix64's finaliser
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

}  // namespace

std::vector<std::pair<Vec3, Vec3>> feature_pairs() {
    // (light, view) in Bonn degrees: normal, oblique, grazing, back-scatter and mirror pairs.
    static const std::array<std::array<double, 4>, kFeaturePairs> angles = {{{0, 0, 0, 0},
                                                                             {30, 0, 30, 180},
                                                                             {30, 120, 0, 0},
                                                                             {45, 240, 45, 60},
                                                                             {60, 60, 30, 240},
                                                                             {60, 180, 60, 0},
                                                                             {60, 300, 15, 120},
                                                                             {75, 0, 75, 180},
                                                                             {75, 90, 45, 270},
                                                                             {15, 200, 60, 90},
                                                                             {45, 330, 45, 330},
                                                                             {45, 150, 45, 330}}};
    std::vector<std::pair<Vec3, Vec3>> pairs;
    for (const auto& a : angles) pairs.emplace_back(direction_from_angles({a[0], a[1]}), direction_from_angles({a[2], a[3]}));
    return pairs;
}

Exemplar exemplar_from_model(const ModelFile& model, bool periodic, unsigned threads) {
    require(!model.levels.empty() && model.levels[0].width > 0 && model.levels[0].height > 0, "the model has no texels to synthesize from");
    const uint32_t w = model.levels[0].width, h = model.levels[0].height;
    const auto pairs = feature_pairs();
    const uint32_t dims = kFeaturePairs * 3;
    std::vector<float> features(std::size_t{w} * h * dims);
    parallel_for(0, h, threads, [&](std::size_t y) {
        for (uint32_t x = 0; x < w; ++x) {
            const PlaneModel texel(model.shape, texel_planes(model, 0, x, static_cast<uint32_t>(y)));
            float* out = &features[(y * w + x) * dims];
            for (std::size_t p = 0; p < pairs.size(); ++p) {
                const Vec3 v = texel(pairs[p].first, pairs[p].second);
                for (int c = 0; c < 3; ++c) out[p * 3 + std::size_t(c)] = static_cast<float>(std::max(0.0, v[c]));  // as shown
            }
        }
    });
    return exemplar_from_features(w, h, dims, std::move(features), periodic, threads);
}

Exemplar exemplar_from_store(const LevelStore& store, bool periodic, unsigned threads) {
    require(store.level_count() > 0 && store.sample_count() > 0, store.dir().string(), ": the store has no texels to synthesize from");
    const LevelSize size = store.level_size(0);
    const std::size_t samples = store.sample_count(), used = std::min<std::size_t>(samples, kDatasetFeatureSamples);
    const uint32_t channels = store.channels();
    const auto dims = static_cast<uint32_t>(used * channels);
    std::vector<float> features(std::size_t{size.width} * size.height * dims);
    parallel_for(0, size.height, threads, [&](std::size_t y) {
        std::vector<float> texel(store.values_per_texel());
        for (uint32_t x = 0; x < size.width; ++x) {
            store.read_texel(0, x, static_cast<uint32_t>(y), texel);
            float* out = &features[(y * size.width + x) * dims];
            for (std::size_t i = 0; i < used; ++i) {
                const std::size_t sample = i * samples / used;  // evenly spread over the samples
                for (uint32_t c = 0; c < channels; ++c) out[i * channels + c] = texel[sample * channels + c];
            }
        }
    });
    return exemplar_from_features(size.width, size.height, dims, std::move(features), periodic, threads);
}

Exemplar exemplar_from_features(uint32_t width, uint32_t height, uint32_t feature_dims, std::vector<float> features, bool periodic,
                                unsigned threads) {
    require(width > 0 && height > 0 && feature_dims > 0, "the exemplar is empty (", width, "x", height, " texels of ", feature_dims, " values)");
    require(features.size() == std::size_t{width} * height * feature_dims, "the exemplar's features do not match its size");
    for (float v : features) require(std::isfinite(v), "the exemplar's features hold a value that is not finite");
    Exemplar e;
    e.width = width, e.height = height, e.periodic = periodic, e.feature_dims = feature_dims;
    e.features = std::move(features);
    const std::size_t n = std::size_t{width} * height;
    const Addressing at{width, height, periodic};
    const std::vector<float> reduced = principal_components(e.features, n, feature_dims, kAppearanceDims);
    uint32_t top = 0;
    while ((1u << top) < std::max(width, height)) ++top;
    e.levels = top + 1;
    e.appearance.resize(e.levels);
    for (uint32_t level = 0; level < e.levels; ++level) {
        const int64_t h = e.spacing(level);
        const std::vector<float> blurred = gaussian_blur(reduced, at, kAppearanceDims, 0.5 * double(h - 1));
        constexpr std::size_t kWindow = 25 * kAppearanceDims;
        std::vector<float> windows(n * kWindow);
        parallel_for(0, height, threads, [&](std::size_t y) {
            for (int64_t x = 0; x < width; ++x) {
                float* out = &windows[(y * width + std::size_t(x)) * kWindow];
                for (int64_t dy = -2; dy <= 2; ++dy)
                    for (int64_t dx = -2; dx <= 2; ++dx, out += kAppearanceDims)
                        std::copy_n(&blurred[at.index(x + h * dx, int64_t(y) + h * dy) * kAppearanceDims], kAppearanceDims, out);
            }
        });
        e.appearance[level] = principal_components(windows, n, kWindow, kAppearanceDims);
    }
    // k-coherence at the finest level: each texel's most similar others, outside its own 5 x 5
    // (whose texels are its nearest in appearance, mostly): the nearest 48 from a k-d tree (exact
    // search), brute force for a texel whose 48 are all around it.
    const std::vector<float>& fine = e.appearance.back();
    e.similar.assign(n * Exemplar::kCoherence, 0);
    const AppearanceCloud cloud{fine};
    AppearanceTree tree(int(kAppearanceDims), cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    parallel_for(0, n, threads, [&](std::size_t t) {
        auto near_t = [&](std::size_t u) { return at.within_window(t, u); };
        constexpr std::size_t kQuery = 48;
        std::array<std::size_t, kQuery> found{};
        std::array<float, kQuery> distances{};
        const std::size_t got = tree.knnSearch(&fine[t * kAppearanceDims], std::min(kQuery, n), found.data(), distances.data());
        std::vector<uint32_t> chosen;
        for (std::size_t i = 0; i < got && chosen.size() < Exemplar::kCoherence; ++i)
            if (!near_t(found[i])) chosen.push_back(static_cast<uint32_t>(found[i]));
        if (chosen.size() < Exemplar::kCoherence) {
            std::vector<std::pair<double, uint32_t>> all;
            for (std::size_t u = 0; u < n; ++u)
                if (!near_t(u)) all.emplace_back(squared_distance(&fine[t * kAppearanceDims], &fine[u * kAppearanceDims]), uint32_t(u));
            std::sort(all.begin(), all.end());
            chosen.clear();
            for (std::size_t i = 0; i < all.size() && chosen.size() < Exemplar::kCoherence; ++i) chosen.push_back(all[i].second);
        }
        while (chosen.size() < Exemplar::kCoherence) chosen.push_back(static_cast<uint32_t>(t));  // an exemplar of at most 5 x 5
        for (uint32_t k = 0; k < Exemplar::kCoherence; ++k) e.similar[t * Exemplar::kCoherence + k] = chosen[k];
    });
    return e;
}

TextureMap synthesize(const Exemplar& e, const SynthesisOptions& options, const std::function<void(uint32_t, uint32_t)>& progress) {
    require(e.width > 0 && e.height > 0 && e.levels > 0, "the exemplar is empty");
    require(options.width >= 1 && options.height >= 1 && options.width <= 16384 && options.height <= 16384,
            "the output size must be 1 to 16384 texels per side, got ", options.width, "x", options.height);
    require(options.jitter >= 0 && options.jitter <= 1, "the jitter must be in [0, 1], got ", options.jitter);
    const uint32_t top = e.levels - 1;
    // The coarsest grid: one texel per 2^top output texels, grown by 2 per level.
    CoordinateGrid grid;
    grid.width = (options.width + (1u << top) - 1) >> top;
    grid.height = (options.height + (1u << top) - 1) >> top;
    grid.coords.assign(std::size_t{grid.width} * grid.height * 2, 0);
    CorrectionLevel correction{e.width, e.height, e.periodic, 1, {}, e.similar};
    std::optional<TextureCorrectionKernel> kernel;
    if (options.device != nullptr) kernel.emplace(*options.device);
    for (uint32_t level = 0; level <= top; ++level) {
        const uint32_t h = e.spacing(level);
        correction.spacing = h;
        const int64_t cw = grid.width, ch = grid.height;
        if (level > 0) {  // upsampling: each child its parent's coordinate plus h times its offset
            std::vector<int32_t> up(std::size_t(4 * cw * ch) * 2);
            for (int64_t y = 0; y < 2 * ch; ++y)
                for (int64_t x = 0; x < 2 * cw; ++x) {
                    const std::size_t parent = std::size_t((y / 2) * cw + x / 2) * 2, child = std::size_t(y * 2 * cw + x) * 2;
                    up[child] = grid.coords[parent] + int32_t(h * uint32_t(x % 2));
                    up[child + 1] = grid.coords[parent + 1] + int32_t(h * uint32_t(y % 2));
                }
            grid.coords = std::move(up);
            grid.width *= 2, grid.height *= 2;
        }
        // Jitter (where asked at this spacing), then every coordinate kept inside.
        const int64_t gw = grid.width, gh = grid.height;
        const bool jittered = options.jitter > 0 && h >= options.jitter_min_spacing;
        for (int64_t y = 0; y < gh; ++y)
            for (int64_t x = 0; x < gw; ++x) {
                const std::size_t i = std::size_t(y * gw + x) * 2;
                int64_t sx = grid.coords[i], sy = grid.coords[i + 1];
                if (jittered) {
                    const uint64_t r = mix(mix(mix(options.seed) ^ level) ^ uint64_t(y * gw + x));
                    const double jx = double(r & 0xffffffff) / 4294967295.0 * 2 - 1, jy = double(r >> 32) / 4294967295.0 * 2 - 1;
                    sx += static_cast<int64_t>(std::floor(double(h) * options.jitter * jx + 0.5));
                    sy += static_cast<int64_t>(std::floor(double(h) * options.jitter * jy + 0.5));
                }
                keep_inside(correction, sx, sy);
                grid.coords[i] = static_cast<int32_t>(sx);
                grid.coords[i + 1] = static_cast<int32_t>(sy);
            }

        // Correction, at every level of a periodic exemplar (its coarse neighbourhoods wrap, over the
        // stack's blur), and where a neighbourhood fits inside a non-periodic one.
        const bool correct = (e.periodic ? h : 2 * h) < std::min(e.width, e.height);
        if (correct && options.passes > 0) {
            const std::vector<int32_t> appearance = quantize_appearance(e.appearance[level]);
            correction.appearance = appearance;
            if (kernel)
                kernel->run(correction, grid, options.passes);
            else
                correct_on_cpu(correction, grid, options.passes, options.threads);
        }
        if (progress) progress(level + 1, e.levels);
    }
    TextureMap map;
    map.width = options.width, map.height = options.height;
    map.exemplar_width = e.width, map.exemplar_height = e.height;
    map.coords.resize(std::size_t{map.width} * map.height * 2);
    for (uint32_t y = 0; y < map.height; ++y)
        for (uint32_t x = 0; x < map.width; ++x) {
            const std::size_t i = (std::size_t{y} * map.width + x) * 2, from = (std::size_t{y} * grid.width + x) * 2;
            map.coords[i] = static_cast<uint32_t>(grid.coords[from]);
            map.coords[i + 1] = static_cast<uint32_t>(grid.coords[from + 1]);
        }
    return map;
}

std::vector<double> neighbourhood_distances(const Exemplar& e, const TextureMap& map) {
    require(map.exemplar_width == e.width && map.exemplar_height == e.height, "the map was made for a ", map.exemplar_width, "x",
            map.exemplar_height, " exemplar, not this ", e.width, "x", e.height, " one");
    const Addressing at{e.width, e.height, e.periodic};
    const std::vector<float>& fine = e.appearance.back();
    std::vector<double> out(std::size_t{map.width} * map.height);
    for (uint32_t y = 0; y < map.height; ++y)
        for (uint32_t x = 0; x < map.width; ++x) {
            std::array<const float*, 8> wanted;
            for (std::size_t n = 0; n < 8; ++n) {
                const auto nx = static_cast<uint32_t>((int64_t(x) + kNeighbours[n][0] + map.width) % map.width);
                const auto ny = static_cast<uint32_t>((int64_t(y) + kNeighbours[n][1] + map.height) % map.height);
                wanted[n] = &fine[at.index(map.x(nx, ny), map.y(nx, ny)) * kAppearanceDims];
            }
            out[std::size_t{y} * map.width + x] = neighbourhood_distance(fine, at, map.x(x, y), map.y(x, y), 1, wanted);
        }
    return out;
}

std::vector<double> exemplar_self_distances(const Exemplar& e) {
    const Addressing at{e.width, e.height, e.periodic};
    const std::vector<float>& fine = e.appearance.back();
    const std::size_t n = std::size_t{e.width} * e.height;
    std::vector<double> out(n);
    parallel_for(0, n, 0, [&](std::size_t t) {
        const int64_t tx = int64_t(t % e.width), ty = int64_t(t / e.width);
        std::array<const float*, 8> wanted;
        for (std::size_t k = 0; k < 8; ++k) wanted[k] = &fine[at.index(tx + kNeighbours[k][0], ty + kNeighbours[k][1]) * kAppearanceDims];
        double best = std::numeric_limits<double>::max();
        for (std::size_t u = 0; u < n; ++u) {
            if (at.within_window(t, u)) continue;
            best = std::min(best, neighbourhood_distance(fine, at, int64_t(u % e.width), int64_t(u / e.width), 1, wanted));
        }
        out[t] = best;
    });
    return out;
}

}  // namespace btf
