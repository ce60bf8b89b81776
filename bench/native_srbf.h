// The benchmark's rival: the SRBF objective and gradient (the same math as
// shaders/srbf_objective.comp, in float) as optimised native C++: structure-of-arrays over samples,
// loops vectorised with OpenMP SIMD (-O3 -march=native), texels spread over the cores. It exists to
// be measured against the Vulkan kernel on the same CPU (bench_objective); the fitter uses the
// kernel, and the double CPU twin in compute/model/srbf_model.cpp stays the reference for both.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "model/srbf_model.h"

namespace btf::bench {

class NativeSrbfObjective {
public:
    NativeSrbfObjective(const ModelShape& shape, const SampleDirections& samples);
    // Every texel t of `data_half_bits` (texel-major, samples * 3 halves each) with parameters
    // params[t * P ..]: objective[t] and gradient[t * P ..]. Runs on all cores.
    void evaluate(std::span<const uint16_t> data_half_bits, std::span<const float> params, std::size_t texels,
                  std::span<double> objective, std::span<float> gradient) const;

private:
    ModelShape shape_;
    std::size_t samples_;
    std::vector<float> wi_[3], wo_[3];
};

}  // namespace btf::bench
