// Factorisation baselines for the SRBF model at equal size, and how every method predicts direction
// pairs it was not fitted on.
//
// The data of one mip level: N texels x S samples x RGB (the level store's values as floats). The
// samples are split into training pairs and held-out pairs (the same split the SRBF fit uses).
//
//   svd       truncated SVD (Eigen's BDCSVD) of the N x 3T matrix of the training pairs (T pairs,
//             column 3k + c = pair k, channel c), no mean: U_r, S_r, V_r in fp32, 4 (N r + r + 3T r) bytes.
//   pca-view  per view, PCA (mean + BDCSVD of the centred N x 3T_v matrix of that view's training
//             pairs): 4 (N r + 3T_v r + 3T_v) bytes per view, the same r for every view.
//   interp    no model: the measured training values themselves (4 N 3T bytes): what interpolation
//             alone gets on the held-out pairs.
//
// Unseen pairs: every method, SRBF excepted, predicts a held-out pair (l, v) as the inverse-square-
// distance weighted mean of its reconstruction at the kNeighbours training pairs nearest in
// d^2 = |l - l'|^2 + |v - v'|^2 (unit vectors). The SRBF model evaluates the pair itself.
//
// RMS everywhere: sqrt of the mean over texels, pairs and channels of the squared difference, the
// fitter's definition (FitResult's levels).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "model/directions.h"

namespace btf::bench {

inline constexpr std::size_t kNeighbours = 4;

struct LevelData {
    std::size_t texels = 0, samples = 0;
    std::vector<float> values;       // (texel * samples + sample) * 3 + c
    std::vector<Vec3> lights, views; // per sample
    float at(std::size_t t, std::size_t s, std::size_t c) const { return values[(t * samples + s) * 3 + c]; }
};

// For each held-out pair, its kNeighbours nearest training pairs (positions in `training`) and
// weights summing to 1.
struct Neighbours {
    std::size_t k = 0;
    std::vector<uint32_t> index;  // holdout.size() * k
    std::vector<double> weight;
};
Neighbours nearest_training_pairs(std::span<const Vec3> lights, std::span<const Vec3> views, std::span<const uint32_t> training,
                                  std::span<const uint32_t> holdout, std::size_t k = kNeighbours);

struct BaselineResult {
    std::string method;        // "svd", "pca-view", "interp"
    std::size_t rank = 0;
    std::size_t bytes = 0;     // of the baseline's representation (fp32)
    double rms = 0;            // on the training pairs
    double holdout_rms = 0;    // on the held-out pairs (0 when there are none)
    double seconds = 0;        // decomposition (amortised: the SVD is computed once per level and split) + evaluation
};

// The byte counts of the methods (see above) and the largest rank whose bytes are within a budget
// (0 when not even rank 1 fits; for pca-view rank 0 means the means alone, which may exceed the budget).
std::size_t svd_bytes(std::size_t texels, std::size_t training_pairs, std::size_t rank);
std::size_t pca_view_bytes(std::size_t texels, std::span<const std::size_t> training_pairs_per_view, std::size_t rank);
std::size_t svd_rank_for_bytes(std::size_t texels, std::size_t training_pairs, std::size_t budget);
std::size_t pca_view_rank_for_bytes(std::size_t texels, std::span<const std::size_t> training_pairs_per_view, std::size_t budget);

// One level's data with its training / held-out split, decomposed once, evaluated at any rank.
class Baselines {
public:
    // view_of[s]: the index of sample s's view (for pca-view); training and holdout index samples.
    Baselines(const LevelData& data, std::vector<uint32_t> training, std::vector<uint32_t> holdout, std::vector<uint32_t> view_of);
    ~Baselines();
    Baselines(const Baselines&) = delete;
    Baselines& operator=(const Baselines&) = delete;

    std::size_t texels() const { return data_.texels; }
    std::size_t training_pairs() const { return training_.size(); }
    const std::vector<std::size_t>& training_pairs_per_view() const { return per_view_count_; }

    BaselineResult svd(std::size_t rank);
    BaselineResult pca_view(std::size_t rank);
    BaselineResult interp();
    // The RMS of the data itself on the training pairs (the scale the errors compare with).
    double data_rms() const;

private:
    struct Svd;
    const LevelData& data_;
    std::vector<uint32_t> training_, holdout_, view_of_;
    std::vector<std::size_t> per_view_count_;
    Neighbours neighbours_;
    Svd* svd_ = nullptr;                 // computed on first use
    std::vector<Svd*> view_svd_;         // per view, on first use
    double svd_seconds_ = 0, pca_seconds_ = 0;
    // RMS of a reconstruction of the training pairs (N x 3T, column-major like Eigen's default) on
    // the training and, through the neighbours, on the held-out pairs.
    std::pair<double, double> score(std::span<const float> recon) const;
};

}  // namespace btf::bench
