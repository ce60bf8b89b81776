// The initial guess of the coarsest level by expectation maximisation (thesis §3.3.1).
//
// The texel's values are read as an unnormalised density over its samples (luminance, clipped at
// 0), and the lobes as a mixture over it: the E step gives every sample's responsibilities
// r_js = A_j G_j(s) / sum_l A_l G_l(s); the M step moves each lobe's centre in each mode to the
// responsibility- and value-weighted mean direction of that mode's psi_k(s), sets the bandwidth from
// that mean's length R as for a von Mises-Fisher lobe (lambda ~ R (3 - R^2) / (1 - R^2), Banerjee et
// al. 2005), and the lobe's weight A_j to its share of the values. The mode angles stay at the
// reparameterization's start, as every lobe's lobe order does (the fit after it keeps it). Finally
// the RGB amplitudes F are solved by linear least squares. Deterministic: lobes start from the same
// spread as default_params.
#pragma once

#include <span>
#include <vector>

#include "model/srbf_model.h"

namespace btf {

// Parameters for one texel's data (samples * 3 values); `iterations` EM steps (0: only the
// default spread and the least-squares amplitudes).
std::vector<double> em_start(const ModelShape& shape, const SampleDirections& samples, std::span<const float> data,
                             int iterations = 30);

// The weighted normal equations of the amplitudes for fixed nonlinear parameters:
//   A[j][l] = sum_s w_s G_j(s) G_l(s) (J x J, row-major, full),  B[j][c] = sum_s w_s G_j(s) data[s, c]
// The double twin of shaders/srbf_gram.comp.
struct AmplitudeSystem {
    std::vector<double> A, B;
};
AmplitudeSystem srbf_gram(const ModelShape& shape, std::span<const double> params, const SampleDirections& samples,
                          std::span<const float> data);
// Solves A F = B (with a ridge of 1e-6 of A's mean diagonal, so empty lobes get F = 0) and writes F
// into params.
void solve_amplitude_system(const ModelShape& shape, const AmplitudeSystem& system, std::span<double> params);

// Amplitudes F by weighted linear least squares, every other parameter as given: the two above.
void solve_amplitudes(const ModelShape& shape, std::span<double> params, const SampleDirections& samples,
                      std::span<const float> data);

}  // namespace btf
