// The SRBF model's parameter layout and constants, defined once for the shaders (GLSL #include) and
// the C++ code (compute/model/srbf_model.h wraps these in typed functions). Only #defines: valid in both.
//
// Per texel, a model with J lobes and K modes has SRBF_PARAMS(J, K) floats, all unconstrained (the
// optimiser's variables; the maps to the model's quantities are in compute/model/srbf_model.h):
//   [0, K)                     u_k: the mode's reparameterization angle alpha_k = ALPHA_MIN +
//                              (ALPHA_MAX - ALPHA_MIN) * sigmoid(ALPHA_STEEPNESS u_k), (a_k, b_k) = (cos, sin) alpha_k
//   then per lobe j, SRBF_LOBE_STRIDE(K) floats at SRBF_LOBE_OFFSET(K, j):
//     +0, +1, +2               F_j: RGB amplitude, unconstrained (negative lobes allowed)
//     +3 + 4k .. +5 + 4k       q_jk: the lobe centre xi_jk = q_jk / |q_jk| (smoothed norm)
//     +6 + 4k                  s_jk: bandwidth lambda_jk = exp(log LAMBDA_MIN +
//                              (log LAMBDA_MAX - log LAMBDA_MIN) * sigmoid(s_jk))
#ifndef BTF_SRBF_LAYOUT_H
#define BTF_SRBF_LAYOUT_H

#define SRBF_MAX_LOBES 64
#define SRBF_MAX_MODES 4

#define SRBF_LOBE_STRIDE(K) (3 + 4 * (K))
#define SRBF_LOBE_OFFSET(K, j) ((K) + (j) * SRBF_LOBE_STRIDE(K))
#define SRBF_PARAMS(J, K) ((K) + (J) * SRBF_LOBE_STRIDE(K))
#define SRBF_F_OFFSET(K, j) SRBF_LOBE_OFFSET(K, j)
#define SRBF_Q_OFFSET(K, j, k) (SRBF_LOBE_OFFSET(K, j) + 3 + 4 * (k))
#define SRBF_S_OFFSET(K, j, k) (SRBF_LOBE_OFFSET(K, j) + 6 + 4 * (k))

// Bandwidth bounds. lambda = 1000 is a lobe ~2.6 degrees wide at half maximum, far sharper than a
// 15-degree direction sampling resolves; lambda = 0.01 is nearly constant over the sphere.
#define SRBF_LAMBDA_MIN 0.01
#define SRBF_LAMBDA_MAX 1000.0

// Reparameterization angle bounds, in radians (-35 and 125 degrees). a*wi + b*wo vanishes for
// wi = wo when b = -a, i.e. alpha = 135 or -45 degrees; 10 degrees of margin keep |a wi + b wo| >=
// sqrt(1 + sin(250 deg)) = 0.245 there, so the optimiser cannot exploit a singular normalisation.
// The fixed sets' angles (45, 0, 90, -26.57 degrees) lie inside.
#define SRBF_ALPHA_MIN (-0.6108652381980153)
#define SRBF_ALPHA_MAX 2.1816615649929116
// alpha = ALPHA_MIN + (ALPHA_MAX - ALPHA_MIN) sigmoid(STEEPNESS u): a unit step in u moves alpha by
// at most STEEPNESS * 40 degrees.
#define SRBF_ALPHA_STEEPNESS 0.25

// Smoothed norms: normalize(v) = v / sqrt(|v|^2 + EPS). They keep |psi| < 1 and |xi| < 1, so every
// exponent sum_k lambda (psi . xi - 1) stays <= 0, and keep psi and its gradient finite where
// a wi + b wo vanishes (opposite grazing directions with a = b). EPS is small enough that the bias
// it puts on |psi| (EPS / 2 relative) stays below 1e-7 in the exponent even at LAMBDA_MAX.
#define SRBF_PSI_EPS 1e-10
#define SRBF_XI_EPS 1e-12

// Reparameterization families (the shader's REPARAM define).
#define SRBF_REPARAM_LINEAR 0   // psi_k = normalize(a_k wi + b_k wo) for every mode
#define SRBF_REPARAM_MIRROR 1   // mode 0 is the mirror of wi about the normal; the others linear

#endif
