#include "fit/texel_objectives.h"

#include <algorithm>

#include "base/error.h"
#include "base/parallel.h"
#include "base/timing.h"
#include "fit/em_start.h"

namespace btf {

std::vector<uint8_t> free_parameter_mask(const ModelShape& shape) {
    std::vector<uint8_t> mask(shape.param_count(), 1);
    if (!shape.fits_angles())
        for (uint32_t k = 0; k < shape.modes; ++k) mask[k] = 0;
    return mask;
}

CpuTexelObjective::CpuTexelObjective(const ModelShape& shape, const SampleDirections& samples,
                                     std::span<const float> data)
    : shape_(shape), samples_(samples), data_(data), texels_(samples.size() ? data.size() / (samples.size() * 3) : 0) {
    shape.validate();
    require(samples.size() > 0 && data.size() == texels_ * samples.size() * 3, "CpuTexelObjective: ", data.size(),
            " data values are not a whole number of texels of ", samples.size(), " RGB samples");
}

void CpuTexelObjective::evaluate(std::span<const uint32_t> problems, std::span<const double> points,
                                 std::span<double> values, std::span<double> gradients) {
    const std::size_t P = shape_.param_count(), S3 = samples_.size() * 3;
    for (std::size_t i = 0; i < problems.size(); ++i) {
        require(problems[i] < texels_, "CpuTexelObjective: texel ", problems[i], " of ", texels_);
        values[i] = srbf_objective(shape_, points.subspan(i * P, P), samples_, data_.subspan(problems[i] * S3, S3),
                                   gradients.subspan(i * P, P));
    }
}

void DeviceTexelObjective::evaluate(std::span<const uint32_t> problems, std::span<const double> points,
                                    std::span<double> values, std::span<double> gradients) {
    params_.assign(points.begin(), points.end());
    gradient_.resize(gradients.size());
    kernel_->evaluate(problems, params_, values, gradient_, amplitudes_);
    std::copy(gradient_.begin(), gradient_.end(), gradients.begin());
}

void DeviceVarProObjective::project(std::span<const uint32_t> problems, std::span<double> points) {
    const ModelShape& shape = kernel_->shape();
    const std::size_t P = shape.param_count(), J = shape.lobes, G = kernel_->gram_size(), NA = J * (J + 1) / 2;
    params_.assign(points.begin(), points.end());
    gram_.resize(problems.size() * G);
    kernel_->gram(problems, params_, gram_);
    const AddsSeconds timed(solve_seconds_);
    // The texels' solves over the cores, kSolveChunk at a time (the device is idle meanwhile).
    constexpr std::size_t kSolveChunk = 64;
    parallel_for_chunks(problems.size(), kSolveChunk, 0, [&](std::size_t first, std::size_t last) {
        AmplitudeSystem system;
        system.A.resize(J * J);
        system.B.resize(J * 3);
        for (std::size_t i = first; i < last; ++i) {
            const float* g = &gram_[i * G];
            for (std::size_t j = 0; j < J; ++j)
                for (std::size_t l = 0; l <= j; ++l) system.A[j * J + l] = system.A[l * J + j] = g[j * (j + 1) / 2 + l];
            for (std::size_t k = 0; k < J * 3; ++k) system.B[k] = g[NA + k];
            solve_amplitude_system(shape, system, points.subspan(i * P, P));
        }
    });
}

void DeviceVarProObjective::evaluate(std::span<const uint32_t> problems, std::span<const double> points,
                                     std::span<double> values, std::span<double> gradients) {
    const std::size_t P = parameter_count();
    std::vector<double> projected(points.begin(), points.end());
    project(problems, projected);
    params_.assign(projected.begin(), projected.end());
    gradient_.resize(gradients.size());
    kernel_->evaluate(problems, params_, values, gradient_, Amplitudes::held);  // the solver does not move them
    std::copy(gradient_.begin(), gradient_.end(), gradients.begin());
    // Kept for project_and_evaluate: the point, and of the projected one only what project() changed.
    const ModelShape& shape = kernel_->shape();
    const std::size_t F = 3 * std::size_t{shape.lobes};
    const std::size_t ids = problems.empty() ? 0 : std::size_t(*std::max_element(problems.begin(), problems.end())) + 1;
    if (ids > last_version_.size()) {
        last_version_.resize(ids, 0);
        last_point_.resize(ids * P), last_amplitudes_.resize(ids * F), last_value_.resize(ids);
    }
    for (std::size_t i = 0; i < problems.size(); ++i) {
        const std::size_t id = problems[i];
        last_version_[id] = kernel_->inputs_version();
        std::copy_n(&points[i * P], P, &last_point_[id * P]);
        for (uint32_t j = 0; j < shape.lobes; ++j) std::copy_n(&projected[i * P + shape.lobe_offset(j)], 3, &last_amplitudes_[id * F + 3 * j]);
        last_value_[id] = values[i];
    }
}

void DeviceVarProObjective::project_and_evaluate(std::span<const uint32_t> problems, std::span<double> points,
                                                 std::span<double> values) {
    const std::size_t P = parameter_count();
    const auto recalled = [&](std::size_t i) {
        const std::size_t id = problems[i];
        return id < last_version_.size() && last_version_[id] == kernel_->inputs_version() &&
               std::equal(&points[i * P], &points[i * P] + P, &last_point_[id * P]);
    };
    std::vector<uint32_t> missed_ids;
    std::vector<double> missed_points;
    for (std::size_t i = 0; i < problems.size(); ++i)
        if (!recalled(i)) missed_ids.push_back(problems[i]), missed_points.insert(missed_points.end(), &points[i * P], &points[i * P] + P);
    if (!missed_ids.empty()) {  // evaluated now, and so kept
        std::vector<double> missed_values(missed_ids.size()), gradients(missed_points.size());
        evaluate(missed_ids, missed_points, missed_values, gradients);
    }
    const ModelShape& shape = kernel_->shape();
    const std::size_t F = 3 * std::size_t{shape.lobes};
    for (std::size_t i = 0; i < problems.size(); ++i) {
        const std::size_t id = problems[i];
        for (uint32_t j = 0; j < shape.lobes; ++j) std::copy_n(&last_amplitudes_[id * F + 3 * j], 3, &points[i * P + shape.lobe_offset(j)]);
        values[i] = last_value_[id];
    }
}

std::vector<uint8_t> varpro_free_mask(const ModelShape& shape) {
    std::vector<uint8_t> mask = free_parameter_mask(shape);
    for (uint32_t j = 0; j < shape.lobes; ++j)
        for (std::size_t c = 0; c < 3; ++c) mask[shape.lobe_offset(j) + c] = 0;
    return mask;
}

VarProObjective::VarProObjective(BatchObjective& base, const ModelShape& shape, const SampleDirections& samples,
                                 std::span<const float> data)
    : base_(&base), shape_(shape), samples_(samples), data_(data) {
    require(base.parameter_count() == shape.param_count(), "VarProObjective: the base objective has ",
            base.parameter_count(), " parameters, ", shape.describe(), " has ", shape.param_count());
}

void VarProObjective::project(std::span<const uint32_t> problems, std::span<double> points) const {
    const std::size_t P = shape_.param_count(), S3 = samples_.size() * 3;
    for (std::size_t i = 0; i < problems.size(); ++i) {
        require((problems[i] + 1) * S3 <= data_.size(), "VarProObjective: texel ", problems[i], " has no data");
        solve_amplitudes(shape_, points.subspan(i * P, P), samples_, data_.subspan(problems[i] * S3, S3));
    }
}

void VarProObjective::evaluate(std::span<const uint32_t> problems, std::span<const double> points,
                               std::span<double> values, std::span<double> gradients) {
    projected_.assign(points.begin(), points.end());
    project(problems, projected_);
    base_->evaluate(problems, projected_, values, gradients);
}

}  // namespace btf
