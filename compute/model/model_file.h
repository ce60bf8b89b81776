// Reading and writing SRBF model files (proto/model-format.md): every fitted mip level as planes
// ready for upload as texture-array layers, with a JSON header and a checksum. This part of the
// library needs neither Vulkan nor the fitter (target btf_model_io), so that viewers link it alone.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/precision.h"
#include "model/srbf_model.h"

namespace btf {

inline constexpr uint32_t kModelFormatVersion = 1;

struct ModelLevel {
    uint32_t width = 0, height = 0;
    double rms = 0;             // the fit's RMS on its training samples (0 when unknown)
    std::vector<float> planes;  // planes x height x width x 4 values (model_plane_count planes)
};

struct ModelFile {
    ModelShape shape;
    Precision precision = Precision::fp32;  // how the planes are stored in the file
    std::string color = "stored";           // "stored" or "srgb-decoded"
    uint32_t first_level = 0;               // the dataset's mip level of levels[0]
    std::string source_name, source_key;
    std::string software;  // what fitted it (version.h's software_version(); "" in files before it was recorded)
    nlohmann::json fit = nlohmann::json::object();  // the fit's settings
    std::vector<ModelLevel> levels;         // finest first
};

// 1 + J (1 + K): the mode angles, then per lobe its amplitude and (centre, bandwidth) per mode.
std::size_t model_plane_count(const ModelShape& shape);

// Converts texels of optimiser parameters (row-major, param_count() each) to planes, and back
// (the inverse maps clamp to the bounds; srbf_model.h).
std::vector<float> params_to_planes(const ModelShape& shape, std::span<const double> params, std::size_t texels);
std::vector<double> planes_to_params(const ModelShape& shape, std::span<const float> planes, std::size_t texels);

// The model as read_model gives it back once written: every plane value rounded to the file's
// precision (fp16: through IEEE half; fp32: as it is).
ModelFile as_stored(ModelFile model);
// Writes atomically (beside the target, then renamed). Throws btf::Error on an inconsistent model.
void write_model(const std::filesystem::path& file, const ModelFile& model);
// Reads and validates everything; throws btf::Error naming the file and what is wrong.
ModelFile read_model(const std::filesystem::path& file);
// The file's size for a model, to report beside the dataset's.
std::size_t model_file_bytes(const ModelFile& model);

}  // namespace btf
