#include "baselines.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Dense>
#include <Eigen/SVD>

#include "base/error.h"

namespace btf::bench {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
using Index = Eigen::Index;
}  // namespace

Neighbours nearest_training_pairs(std::span<const Vec3> lights, std::span<const Vec3> views, std::span<const uint32_t> training,
                                  std::span<const uint32_t> holdout, std::size_t k) {
    require(!training.empty() || holdout.empty(), "held-out pairs need training pairs to interpolate from");
    Neighbours n;
    n.k = std::min(k, training.size());
    n.index.resize(holdout.size() * n.k);
    n.weight.resize(holdout.size() * n.k);
    std::vector<std::pair<double, uint32_t>> d(training.size());
    for (std::size_t h = 0; h < holdout.size(); ++h) {
        const Vec3 l = lights[holdout[h]], v = views[holdout[h]];
        for (std::size_t i = 0; i < training.size(); ++i) {
            const Vec3 dl = lights[training[i]] - l, dv = views[training[i]] - v;
            d[i] = {glm::dot(dl, dl) + glm::dot(dv, dv), uint32_t(i)};
        }
        std::partial_sort(d.begin(), d.begin() + std::ptrdiff_t(n.k), d.end());
        double sum = 0;
        for (std::size_t j = 0; j < n.k; ++j) sum += 1.0 / (d[j].first + 1e-12);
        for (std::size_t j = 0; j < n.k; ++j) {
            n.index[h * n.k + j] = d[j].second;
            n.weight[h * n.k + j] = 1.0 / (d[j].first + 1e-12) / sum;
        }
    }
    return n;
}

std::size_t svd_bytes(std::size_t texels, std::size_t training_pairs, std::size_t rank) {
    return 4 * rank * (texels + 1 + 3 * training_pairs);
}

std::size_t pca_view_bytes(std::size_t texels, std::span<const std::size_t> per_view, std::size_t rank) {
    std::size_t bytes = 0;
    for (std::size_t t : per_view)
        if (t > 0) bytes += 4 * (texels * rank + 3 * t * rank + 3 * t);
    return bytes;
}

std::size_t svd_rank_for_bytes(std::size_t texels, std::size_t training_pairs, std::size_t budget) {
    std::size_t r = budget / svd_bytes(texels, training_pairs, 1);
    return std::min(r, std::min(texels, 3 * training_pairs));
}

std::size_t pca_view_rank_for_bytes(std::size_t texels, std::span<const std::size_t> per_view, std::size_t budget) {
    std::size_t max_rank = texels;
    for (std::size_t t : per_view)
        if (t > 0) max_rank = std::min(max_rank, 3 * t);
    std::size_t r = 0;
    while (r < max_rank && pca_view_bytes(texels, per_view, r + 1) <= budget) ++r;
    return r;
}

struct Baselines::Svd {
    Eigen::MatrixXf u, v;   // thin
    Eigen::VectorXf s;
    Eigen::VectorXf mean;   // per column (pca-view); empty for the plain SVD
    std::vector<uint32_t> columns;  // pca-view: the positions in training_ of this view's pairs
};

Baselines::Baselines(const LevelData& data, std::vector<uint32_t> training, std::vector<uint32_t> holdout, std::vector<uint32_t> view_of)
    : data_(data), training_(std::move(training)), holdout_(std::move(holdout)), view_of_(std::move(view_of)) {
    require(view_of_.size() == data_.samples, "baselines: one view index per sample");
    require(data_.values.size() == data_.texels * data_.samples * 3, "baselines: the data has the wrong size");
    const uint32_t views = view_of_.empty() ? 0 : *std::max_element(view_of_.begin(), view_of_.end()) + 1;
    per_view_count_.assign(views, 0);
    for (uint32_t s : training_) ++per_view_count_[view_of_[s]];
    neighbours_ = nearest_training_pairs(data_.lights, data_.views, training_, holdout_);
    view_svd_.assign(views, nullptr);
}

Baselines::~Baselines() {
    delete svd_;
    for (Svd* s : view_svd_) delete s;
}

double Baselines::data_rms() const {
    double sum = 0;
    for (std::size_t t = 0; t < data_.texels; ++t)
        for (uint32_t s : training_)
            for (std::size_t c = 0; c < 3; ++c) sum += double(data_.at(t, s, c)) * data_.at(t, s, c);
    return std::sqrt(sum / double(std::max<std::size_t>(1, data_.texels * training_.size() * 3)));
}

std::pair<double, double> Baselines::score(std::span<const float> recon) const {
    const std::size_t N = data_.texels, T = training_.size();
    double sse = 0;
    for (std::size_t k = 0; k < T; ++k)
        for (std::size_t c = 0; c < 3; ++c) {
            const float* col = recon.data() + (3 * k + c) * N;
            for (std::size_t t = 0; t < N; ++t) {
                const double e = double(col[t]) - data_.at(t, training_[k], c);
                sse += e * e;
            }
        }
    double hsse = 0;
    const std::size_t K = neighbours_.k;
    std::vector<double> pred(N);
    for (std::size_t h = 0; h < holdout_.size(); ++h)
        for (std::size_t c = 0; c < 3; ++c) {
            std::fill(pred.begin(), pred.end(), 0.0);
            for (std::size_t j = 0; j < K; ++j) {
                const float* col = recon.data() + (3 * std::size_t{neighbours_.index[h * K + j]} + c) * N;
                const double w = neighbours_.weight[h * K + j];
                for (std::size_t t = 0; t < N; ++t) pred[t] += w * col[t];
            }
            for (std::size_t t = 0; t < N; ++t) {
                const double e = pred[t] - data_.at(t, holdout_[h], c);
                hsse += e * e;
            }
        }
    const double rms = std::sqrt(sse / double(std::max<std::size_t>(1, N * T * 3)));
    const double hrms = holdout_.empty() ? 0.0 : std::sqrt(hsse / double(N * holdout_.size() * 3));
    return {rms, hrms};
}

BaselineResult Baselines::svd(std::size_t rank) {
    const std::size_t N = data_.texels, T = training_.size();
    const Index n = Index(N), m = Index(3 * T);
    if (!svd_) {
        const auto t0 = Clock::now();
        Eigen::MatrixXf a(n, m);
        for (std::size_t k = 0; k < T; ++k)
            for (std::size_t c = 0; c < 3; ++c)
                for (std::size_t t = 0; t < N; ++t) a(Index(t), Index(3 * k + c)) = data_.at(t, training_[k], c);
        Eigen::BDCSVD<Eigen::MatrixXf> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
        svd_ = new Svd{svd.matrixU(), svd.matrixV(), svd.singularValues(), {}, {}};
        svd_seconds_ = since(t0);
    }
    const auto t0 = Clock::now();
    const Index r = std::min(Index(rank), svd_->s.size());
    Eigen::MatrixXf recon = Eigen::MatrixXf::Zero(n, m);
    if (r > 0) recon = svd_->u.leftCols(r) * svd_->s.head(r).asDiagonal() * svd_->v.leftCols(r).transpose();
    BaselineResult out;
    out.method = "svd";
    out.rank = std::size_t(r);
    out.bytes = svd_bytes(N, T, std::size_t(r));
    std::tie(out.rms, out.holdout_rms) = score(std::span<const float>(recon.data(), std::size_t(recon.size())));
    out.seconds = svd_seconds_ + since(t0);
    return out;
}

BaselineResult Baselines::pca_view(std::size_t rank) {
    const std::size_t N = data_.texels, T = training_.size();
    const Index n = Index(N);
    Eigen::MatrixXf recon = Eigen::MatrixXf::Zero(n, Index(3 * T));
    const auto t0 = Clock::now();
    for (std::size_t v = 0; v < view_svd_.size(); ++v) {
        if (per_view_count_[v] == 0) continue;
        if (!view_svd_[v]) {
            const auto d0 = Clock::now();
            Svd* s = new Svd;
            for (std::size_t k = 0; k < T; ++k)
                if (view_of_[training_[k]] == v) s->columns.push_back(uint32_t(k));
            const Index m = Index(3 * s->columns.size());
            Eigen::MatrixXf a(n, m);
            for (std::size_t i = 0; i < s->columns.size(); ++i)
                for (std::size_t c = 0; c < 3; ++c)
                    for (std::size_t t = 0; t < N; ++t) a(Index(t), Index(3 * i + c)) = data_.at(t, training_[s->columns[i]], c);
            s->mean = a.colwise().mean().transpose();
            a.rowwise() -= s->mean.transpose();
            Eigen::BDCSVD<Eigen::MatrixXf> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
            s->u = svd.matrixU();
            s->v = svd.matrixV();
            s->s = svd.singularValues();
            view_svd_[v] = s;
            pca_seconds_ += since(d0);
        }
        const Svd& s = *view_svd_[v];
        const Index r = std::min(Index(rank), s.s.size());
        Eigen::MatrixXf block = Eigen::MatrixXf::Zero(n, Index(3 * s.columns.size()));
        if (r > 0) block = s.u.leftCols(r) * s.s.head(r).asDiagonal() * s.v.leftCols(r).transpose();
        block.rowwise() += s.mean.transpose();
        for (std::size_t i = 0; i < s.columns.size(); ++i)
            for (std::size_t c = 0; c < 3; ++c) recon.col(Index(3 * s.columns[i] + c)) = block.col(Index(3 * i + c));
    }
    BaselineResult out;
    out.method = "pca-view";
    out.rank = rank;
    out.bytes = pca_view_bytes(N, per_view_count_, rank);
    std::tie(out.rms, out.holdout_rms) = score(std::span<const float>(recon.data(), std::size_t(recon.size())));
    out.seconds = pca_seconds_ + since(t0);
    return out;
}

BaselineResult Baselines::interp() {
    const auto t0 = Clock::now();
    const std::size_t N = data_.texels, T = training_.size();
    std::vector<float> a(N * 3 * T);
    for (std::size_t k = 0; k < T; ++k)
        for (std::size_t c = 0; c < 3; ++c)
            for (std::size_t t = 0; t < N; ++t) a[(3 * k + c) * N + t] = data_.at(t, training_[k], c);
    BaselineResult out;
    out.method = "interp";
    out.bytes = 4 * a.size();
    std::tie(out.rms, out.holdout_rms) = score(a);
    out.seconds = since(t0);
    return out;
}

}  // namespace btf::bench
