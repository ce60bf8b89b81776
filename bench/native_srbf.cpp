#include "native_srbf.h"

#include <algorithm>
#include <cmath>

#include <Imath/half.h>

#include "base/error.h"

namespace btf::bench {
namespace {

constexpr std::size_t kChunk = 512;  // samples per block: the block's G and psi stay in L1/L2
constexpr int kMaxK = SRBF_MAX_MODES;

inline float sigmoidf(float x) { return 1.0f / (1.0f + std::exp(-x)); }

}  // namespace

NativeSrbfObjective::NativeSrbfObjective(const ModelShape& shape, const SampleDirections& samples)
    : shape_(shape), samples_(samples.size()) {
    shape.validate();
    require(samples.weights.empty(), "the native rival evaluates unweighted objectives only");
    for (int c = 0; c < 3; ++c) {
        wi_[c].resize(samples_);
        wo_[c].resize(samples_);
    }
    for (std::size_t s = 0; s < samples_; ++s)
        for (int c = 0; c < 3; ++c) {
            wi_[c][s] = static_cast<float>(samples.lights[s][c]);
            wo_[c][s] = static_cast<float>(samples.views[s][c]);
        }
}

void NativeSrbfObjective::evaluate(std::span<const uint16_t> data_half_bits, std::span<const float> params,
                                   std::size_t texels, std::span<double> objective, std::span<float> gradient) const {
    const int J = static_cast<int>(shape_.lobes), K = static_cast<int>(shape_.modes);
    const std::size_t P = shape_.param_count(), S = samples_;
    const bool mirror = shape_.reparam == Reparam::mirror;
    const float log_min = std::log(float(SRBF_LAMBDA_MIN)), log_range = std::log(float(SRBF_LAMBDA_MAX / SRBF_LAMBDA_MIN));
    const float alpha_min = float(SRBF_ALPHA_MIN), alpha_range = float(SRBF_ALPHA_MAX - SRBF_ALPHA_MIN);

#pragma omp parallel
    {
        // Per-thread scratch, structure of arrays over one chunk of samples.
        std::vector<float> psi(std::size_t(K) * 3 * kChunk), vv(std::size_t(K) * 3 * kChunk), mm(std::size_t(K) * kChunk);
        std::vector<float> g(std::size_t(J) * kChunk), dexp(std::size_t(J) * kChunk), dp(3 * kChunk), data(3 * kChunk);
        std::vector<float> xi(std::size_t(J) * K * 3), lambda(std::size_t(J) * K), amp(std::size_t(J) * 3);
        std::vector<float> qv(std::size_t(J) * K * 3), qn(std::size_t(J) * K), dlds(std::size_t(J) * K);
        std::vector<double> acc_lobe(std::size_t(J) * (3 + 4 * K));

#pragma omp for schedule(dynamic, 4)
        for (std::size_t t = 0; t < texels; ++t) {
            const float* x = params.data() + t * P;
            float a[kMaxK], b[kMaxK], dadu[kMaxK];
            for (int k = 0; k < K; ++k) {
                const float steep = float(SRBF_ALPHA_STEEPNESS), sg = sigmoidf(steep * x[k]);
                const float alpha = alpha_min + alpha_range * sg;
                a[k] = std::cos(alpha), b[k] = std::sin(alpha), dadu[k] = alpha_range * steep * sg * (1 - sg);
            }
            for (int j = 0; j < J; ++j) {
                const float* lobe = x + SRBF_LOBE_OFFSET(K, j);
                for (int c = 0; c < 3; ++c) amp[std::size_t(j) * 3 + std::size_t(c)] = lobe[c];
                for (int k = 0; k < K; ++k) {
                    const float* q = lobe + 3 + 4 * k;
                    const std::size_t i = std::size_t(j * K + k);
                    const float n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + float(SRBF_XI_EPS));
                    for (int c = 0; c < 3; ++c) qv[i * 3 + std::size_t(c)] = q[c], xi[i * 3 + std::size_t(c)] = q[c] / n;
                    qn[i] = n;
                    const float sg = sigmoidf(q[3]);
                    lambda[i] = std::exp(log_min + log_range * sg);
                    dlds[i] = lambda[i] * log_range * sg * (1 - sg);
                }
            }
            std::fill(acc_lobe.begin(), acc_lobe.end(), 0.0);
            double e_total = 0, d_alpha[kMaxK] = {0, 0, 0, 0};
            const uint16_t* texel_data = data_half_bits.data() + t * S * 3;

            for (std::size_t c0 = 0; c0 < S; c0 += kChunk) {
                const int n = int(std::min(kChunk, S - c0));
                // A: mode directions.
                for (int k = 0; k < K; ++k) {
                    float* px = &psi[std::size_t(k) * 3 * kChunk];
                    float *py = px + kChunk, *pz = py + kChunk;
                    float* vx = &vv[std::size_t(k) * 3 * kChunk];
                    float *vy = vx + kChunk, *vz = vy + kChunk, *m = &mm[std::size_t(k) * kChunk];
                    const float *ix = &wi_[0][c0], *iy = &wi_[1][c0], *iz = &wi_[2][c0];
                    const float *ox = &wo_[0][c0], *oy = &wo_[1][c0], *oz = &wo_[2][c0];
                    if (mirror && k == 0) {
#pragma omp simd
                        for (int s = 0; s < n; ++s) px[s] = -ix[s], py[s] = -iy[s], pz[s] = iz[s];
                        continue;
                    }
                    const float ak = a[k], bk = b[k];
#pragma omp simd
                    for (int s = 0; s < n; ++s) {
                        const float x0 = ak * ix[s] + bk * ox[s], x1 = ak * iy[s] + bk * oy[s], x2 = ak * iz[s] + bk * oz[s];
                        const float norm = std::sqrt(x0 * x0 + x1 * x1 + x2 * x2 + float(SRBF_PSI_EPS));
                        vx[s] = x0, vy[s] = x1, vz[s] = x2, m[s] = norm;
                        px[s] = x0 / norm, py[s] = x1 / norm, pz[s] = x2 / norm;
                    }
                }
                // A: lobes and residuals.
                float pr[3][kChunk];
                for (int c = 0; c < 3; ++c) std::fill(pr[c], pr[c] + n, 0.0f);
                for (int j = 0; j < J; ++j) {
                    float* gj = &g[std::size_t(j) * kChunk];
#pragma omp simd
                    for (int s = 0; s < n; ++s) gj[s] = 0.0f;
                    for (int k = 0; k < K; ++k) {
                        const std::size_t i = std::size_t(j * K + k);
                        const float x0 = xi[i * 3], x1 = xi[i * 3 + 1], x2 = xi[i * 3 + 2], l = lambda[i];
                        const float* px = &psi[std::size_t(k) * 3 * kChunk];
                        const float *py = px + kChunk, *pz = py + kChunk;
#pragma omp simd
                        for (int s = 0; s < n; ++s) gj[s] += l * (px[s] * x0 + py[s] * x1 + pz[s] * x2 - 1.0f);
                    }
                    const float f0 = amp[std::size_t(j) * 3], f1 = amp[std::size_t(j) * 3 + 1], f2 = amp[std::size_t(j) * 3 + 2];
#pragma omp simd
                    for (int s = 0; s < n; ++s) {
                        const float e = std::exp(gj[s]);
                        gj[s] = e;
                        pr[0][s] += f0 * e, pr[1][s] += f1 * e, pr[2][s] += f2 * e;
                    }
                }
                for (int s = 0; s < n; ++s)
                    for (int c = 0; c < 3; ++c) {
                        Imath::half h;
                        h.setBits(texel_data[(c0 + std::size_t(s)) * 3 + std::size_t(c)]);
                        data[std::size_t(c) * kChunk + std::size_t(s)] = float(h);
                    }
                float e_chunk = 0;
#pragma omp simd reduction(+ : e_chunk)
                for (int s = 0; s < n; ++s) {
                    const float r0 = data[std::size_t(s)] - pr[0][s], r1 = data[kChunk + std::size_t(s)] - pr[1][s],
                                r2 = data[2 * kChunk + std::size_t(s)] - pr[2][s];
                    e_chunk += r0 * r0 + r1 * r1 + r2 * r2;
                    dp[std::size_t(s)] = -2.0f * r0, dp[kChunk + std::size_t(s)] = -2.0f * r1, dp[2 * kChunk + std::size_t(s)] = -2.0f * r2;
                }
                e_total += e_chunk;
                // B: each lobe's gradient over the chunk.
                for (int j = 0; j < J; ++j) {
                    const float* gj = &g[std::size_t(j) * kChunk];
                    float* dj = &dexp[std::size_t(j) * kChunk];
                    const float f0 = amp[std::size_t(j) * 3], f1 = amp[std::size_t(j) * 3 + 1], f2 = amp[std::size_t(j) * 3 + 2];
                    float s0 = 0, s1 = 0, s2 = 0;
#pragma omp simd reduction(+ : s0, s1, s2)
                    for (int s = 0; s < n; ++s) {
                        const float d0 = dp[std::size_t(s)], d1 = dp[kChunk + std::size_t(s)], d2 = dp[2 * kChunk + std::size_t(s)];
                        s0 += d0 * gj[s], s1 += d1 * gj[s], s2 += d2 * gj[s];
                        dj[s] = (d0 * f0 + d1 * f1 + d2 * f2) * gj[s];
                    }
                    double* acc = &acc_lobe[std::size_t(j) * std::size_t(3 + 4 * K)];
                    acc[0] += s0, acc[1] += s1, acc[2] += s2;
                    for (int k = 0; k < K; ++k) {
                        const std::size_t i = std::size_t(j * K + k);
                        const float x0 = xi[i * 3], x1 = xi[i * 3 + 1], x2 = xi[i * 3 + 2];
                        const float* px = &psi[std::size_t(k) * 3 * kChunk];
                        const float *py = px + kChunk, *pz = py + kChunk;
                        float sl = 0, sx = 0, sy = 0, sz = 0;
#pragma omp simd reduction(+ : sl, sx, sy, sz)
                        for (int s = 0; s < n; ++s) {
                            sl += dj[s] * (px[s] * x0 + py[s] * x1 + pz[s] * x2 - 1.0f);
                            sx += dj[s] * px[s], sy += dj[s] * py[s], sz += dj[s] * pz[s];
                        }
                        acc[3 + 4 * k] += sx * lambda[i], acc[4 + 4 * k] += sy * lambda[i], acc[5 + 4 * k] += sz * lambda[i];
                        acc[6 + 4 * k] += sl;
                    }
                }
                // C: dE/dpsi summed over lobes, chained to the angles.
                for (int k = 0; k < K; ++k) {
                    if (mirror && k == 0) continue;
                    float hx[kChunk], hy[kChunk], hz[kChunk];
                    std::fill(hx, hx + n, 0.0f), std::fill(hy, hy + n, 0.0f), std::fill(hz, hz + n, 0.0f);
                    for (int j = 0; j < J; ++j) {
                        const std::size_t i = std::size_t(j * K + k);
                        const float cx = xi[i * 3] * lambda[i], cy = xi[i * 3 + 1] * lambda[i], cz = xi[i * 3 + 2] * lambda[i];
                        const float* dj = &dexp[std::size_t(j) * kChunk];
#pragma omp simd
                        for (int s = 0; s < n; ++s) hx[s] += dj[s] * cx, hy[s] += dj[s] * cy, hz[s] += dj[s] * cz;
                    }
                    const float* vx = &vv[std::size_t(k) * 3 * kChunk];
                    const float *vy = vx + kChunk, *vz = vy + kChunk, *m = &mm[std::size_t(k) * kChunk];
                    const float *ix = &wi_[0][c0], *iy = &wi_[1][c0], *iz = &wi_[2][c0];
                    const float *ox = &wo_[0][c0], *oy = &wo_[1][c0], *oz = &wo_[2][c0];
                    const float ak = a[k], bk = b[k];
                    float sa = 0;
#pragma omp simd reduction(+ : sa)
                    for (int s = 0; s < n; ++s) {
                        const float vh = (vx[s] * hx[s] + vy[s] * hy[s] + vz[s] * hz[s]) / (m[s] * m[s]);
                        const float d0 = (hx[s] - vx[s] * vh) / m[s], d1 = (hy[s] - vy[s] * vh) / m[s], d2 = (hz[s] - vz[s] * vh) / m[s];
                        sa += d0 * (-bk * ix[s] + ak * ox[s]) + d1 * (-bk * iy[s] + ak * oy[s]) + d2 * (-bk * iz[s] + ak * oz[s]);
                    }
                    d_alpha[k] += sa;
                }
            }
            // Chain to the unconstrained variables.
            objective[t] = e_total;
            float* gr = gradient.data() + t * P;
            for (int k = 0; k < K; ++k) gr[k] = float(d_alpha[k]) * dadu[k];
            for (int j = 0; j < J; ++j) {
                const double* acc = &acc_lobe[std::size_t(j) * std::size_t(3 + 4 * K)];
                float* lobe = gr + SRBF_LOBE_OFFSET(K, j);
                lobe[0] = float(acc[0]), lobe[1] = float(acc[1]), lobe[2] = float(acc[2]);
                for (int k = 0; k < K; ++k) {
                    const std::size_t i = std::size_t(j * K + k);
                    const float h0 = float(acc[3 + 4 * k]), h1 = float(acc[4 + 4 * k]), h2 = float(acc[5 + 4 * k]);
                    const float* q = &qv[i * 3];
                    const float n2 = qn[i] * qn[i], qh = (q[0] * h0 + q[1] * h1 + q[2] * h2) / n2;
                    lobe[3 + 4 * k] = (h0 - q[0] * qh) / qn[i];
                    lobe[4 + 4 * k] = (h1 - q[1] * qh) / qn[i];
                    lobe[5 + 4 * k] = (h2 - q[2] * qh) / qn[i];
                    lobe[6 + 4 * k] = float(acc[6 + 4 * k]) * dlds[i];
                }
            }
        }
    }
}

}  // namespace btf::bench
