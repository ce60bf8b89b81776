// The SRBF model in GLSL: the maps from the optimiser's variables to the model's quantities, the
// mode directions and the model's value from its quantities, shared by the compute kernels
// (srbf_objective*.comp, srbf_gram*.comp, srbf_reconstruct.comp) and the viewer's fragment shader
// (srbf_material.frag). The double-precision twin of every function here is in compute/model/srbf_model.h/.cpp.
// Nothing here depends on the shader stage.
//
// The including shader defines MODES (K) and REPARAM (SRBF_REPARAM_LINEAR or _MIRROR), and has
// included srbf_layout.h.

const float kLogLambdaMin = log(float(SRBF_LAMBDA_MIN));
const float kLogLambdaRange = log(float(SRBF_LAMBDA_MAX / SRBF_LAMBDA_MIN));
const float kAlphaMin = float(SRBF_ALPHA_MIN);
const float kAlphaRange = float(SRBF_ALPHA_MAX - SRBF_ALPHA_MIN);

float sigmoid(float x) { return 1.0 / (1.0 + exp(-x)); }

// lambda = exp(log LAMBDA_MIN + log(LAMBDA_MAX / LAMBDA_MIN) sigmoid(s)); also dlambda/ds.
float bandwidth(float s, out float d_ds) {
    float sg = sigmoid(s);
    float lambda = exp(kLogLambdaMin + kLogLambdaRange * sg);
    d_ds = lambda * kLogLambdaRange * sg * (1.0 - sg);
    return lambda;
}

// alpha = ALPHA_MIN + range sigmoid(STEEPNESS u); also dalpha/du.
float mode_angle(float u, out float d_du) {
    float sg = sigmoid(float(SRBF_ALPHA_STEEPNESS) * u);
    d_du = kAlphaRange * float(SRBF_ALPHA_STEEPNESS) * sg * (1.0 - sg);
    return kAlphaMin + kAlphaRange * sg;
}

// normalize with a smoothed norm: v / sqrt(|v|^2 + eps), and that norm.
vec3 smooth_normalize(vec3 v, float eps, out float norm) {
    norm = sqrt(dot(v, v) + eps);
    return v / norm;
}

// Whether mode k is a linear combination a wi + b wo (else the mirror of wi).
bool mode_is_linear(int k) { return !(REPARAM == SRBF_REPARAM_MIRROR && k == 0); }

// psi_k for one direction pair; for linear modes also v = a wi + b wo and its smoothed norm m.
vec3 mode_direction(int k, float a, float b, vec3 wi, vec3 wo, out vec3 v, out float m) {
    if (!mode_is_linear(k)) {
        v = vec3(0.0);
        m = 1.0;
        return vec3(-wi.x, -wi.y, wi.z);
    }
    v = a * wi + b * wo;
    return smooth_normalize(v, float(SRBF_PSI_EPS), m);
}

// ---- The model's value from its quantities (alpha_k, unit xi_jk, lambda_jk: what the model file's
// planes hold), T(wi, wo) = sum_j F_j lobe_weight_j. Twin: srbf_predict. ----

// psi_k at (wi, wo) for mode k with angle alpha_k (radians).
vec3 mode_psi(int k, float alpha, vec3 wi, vec3 wo) {
    vec3 v;
    float m;
    return mode_direction(k, cos(alpha), sin(alpha), wi, wo, v, m);
}

// One lobe's factor exp(sum_k lambda_k (psi_k . xi_k - 1)), with centre_bandwidth[k] = (xi_k, lambda_k),
// xi_k unit (so the exponent is <= 0).
float lobe_weight(vec3 psi[MODES], vec4 centre_bandwidth[MODES]) {
    float exponent = 0.0;
    for (int k = 0; k < MODES; ++k) exponent += centre_bandwidth[k].w * (dot(psi[k], centre_bandwidth[k].xyz) - 1.0);
    return exp(exponent);
}
