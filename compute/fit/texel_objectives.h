// The SRBF fit's per-texel objective E_b as a BatchObjective (lbfgs.h), on the Vulkan device and,
// for reference solves and tests, in double on the CPU. Problem ids are texel indices into the
// data given at construction (texel-major, samples * 3 values per texel).
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "fit/lbfgs.h"
#include "kernels/srbf_kernels.h"
#include "model/srbf_model.h"

namespace btf {

// Which parameters the optimiser may move for a shape: all but the mode angles of fixed
// reparameterizations (halfway, mirror).
std::vector<uint8_t> free_parameter_mask(const ModelShape& shape);

class CpuTexelObjective final : public BatchObjective {
public:
    // data: texels * samples * 3 floats. The spans must outlive the objective.
    CpuTexelObjective(const ModelShape& shape, const SampleDirections& samples, std::span<const float> data);
    std::size_t parameter_count() const override { return shape_.param_count(); }
    void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                  std::span<double> gradients) override;

private:
    ModelShape shape_;
    SampleDirections samples_;
    std::span<const float> data_;
    std::size_t texels_;
};

// Evaluates on the device: one dispatch per call, parameters rounded to float on the way in. With
// the amplitudes `held`, their gradient entries are 0 (for callers that use only the values, or that
// solve the amplitudes themselves).
class DeviceTexelObjective final : public BatchObjective {
public:
    // The kernel must already hold the samples and data (set_samples, set_data).
    explicit DeviceTexelObjective(SrbfObjectiveKernel& kernel, Amplitudes amplitudes = Amplitudes::differentiated)
        : kernel_(&kernel), amplitudes_(amplitudes) {}
    std::size_t parameter_count() const override { return kernel_->shape().param_count(); }
    void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                  std::span<double> gradients) override;

private:
    SrbfObjectiveKernel* kernel_;
    Amplitudes amplitudes_;
    std::vector<float> params_, gradient_;
};

// Variable projection (Golub & Pereyra): the amplitudes F enter the model linearly, so at every
// evaluation they are solved by least squares for the given nonlinear parameters (angles, centres,
// bandwidths), and the solver moves only those (F is fixed for it: varpro_free_mask). Since
// dE/dF = 0 at the solved F, the base objective's gradient with F plugged in is the gradient of the
// projected objective. `data` as for CpuTexelObjective. project() writes the solved F into points.
class VarProObjective final : public BatchObjective {
public:
    VarProObjective(BatchObjective& base, const ModelShape& shape, const SampleDirections& samples,
                    std::span<const float> data);
    std::size_t parameter_count() const override { return base_->parameter_count(); }
    void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                  std::span<double> gradients) override;
    void project(std::span<const uint32_t> problems, std::span<double> points) const;

private:
    BatchObjective* base_;
    ModelShape shape_;
    SampleDirections samples_;
    std::span<const float> data_;
    std::vector<double> projected_;
};

// Variable projection on the device: the Gram kernel gives each texel's normal equations, the host
// solves them (J x J), and the objective kernel evaluates with the solved amplitudes: two dispatches
// per round. The solver's F entries are ignored (use varpro_free_mask); project() writes the solved
// ones into points.
class DeviceVarProObjective final : public BatchObjective {
public:
    explicit DeviceVarProObjective(SrbfObjectiveKernel& kernel) : kernel_(&kernel) {}
    std::size_t parameter_count() const override { return kernel_->shape().param_count(); }
    void evaluate(std::span<const uint32_t> problems, std::span<const double> points, std::span<double> values,
                  std::span<double> gradients) override;
    void project(std::span<const uint32_t> problems, std::span<double> points);
    // project() and E_b at the projected points (values), bit for bit what project() and an
    // evaluation give: recalled for each problem whose last evaluate() was at exactly that point on
    // the kernel's current samples and data (where an L-BFGS run ends, nearly always), computed for
    // the others. Saves a fit the Gram and objective dispatches that would repeat its last round.
    void project_and_evaluate(std::span<const uint32_t> problems, std::span<double> points, std::span<double> values);
    // Wall seconds of the host's amplitude solves (J x J per texel) so far: a fit's profile.
    double solve_seconds() const { return solve_seconds_; }

private:
    SrbfObjectiveKernel* kernel_;
    std::vector<float> params_, gram_, gradient_;
    double solve_seconds_ = 0;
    // Each problem id's last evaluation: the kernel's inputs_version then (0: none), the point as
    // given, the amplitudes solved for it (3 J), E_b.
    std::vector<uint64_t> last_version_;
    std::vector<double> last_point_, last_amplitudes_, last_value_;
};

// free_parameter_mask without the amplitudes: what the solver moves under variable projection.
std::vector<uint8_t> varpro_free_mask(const ModelShape& shape);

}  // namespace btf
