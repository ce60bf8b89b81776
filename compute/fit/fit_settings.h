// A fit's settings as data: everything btf-fit's fit options set (btf::FitOptions, the level
// store's options, decoding, the model's precision and the scene's directions), read from and
// written to the JSON object whose keys are the fit option table's (compute/options/fit_option_table.h):
// the server's job options (POST /v1/jobs, "options"), the plan of a sharded fit (btf-shard), and
// btf-fit's flags once read. Defaults are those of the library's structs; nothing here changes how a
// fit runs.
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "base/error.h"
#include "image/image.h"
#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fitter.h"
#include "model/precision.h"

namespace btf {

struct FitSettings {
    FitOptions fit;              // checkpoint, resume, weights and shard are the runner's to set
    StoreOptions store;          // precision, tile_size
    Decode decode = Decode::stored;
    Colours colours = Colours::automatic;
    Precision model_precision = Precision::fp32;
    double max_light_angle = 90, max_view_angle = 90;  // degrees from the normal (scene_weights.h)
};

// A setting that is not one, or has a value it cannot take: what() is "<key> <what is wrong>" (for
// example "lobes must be an integer in 1..64, got 65"), key() the option's JSON key ("" for the
// object itself).
class OptionError : public Error {
public:
    OptionError(std::string key, const std::string& message) : Error(message), key_(std::move(key)) {}
    const std::string& key() const { return key_; }

private:
    std::string key_;
};

// Reads a settings object; every field is optional. Throws OptionError for an unknown field, a value
// of the wrong type or out of its range.
FitSettings fit_settings_from_json(const nlohmann::json& settings);
// Every field with its value: fit_settings_from_json(fit_settings_json(s)) gives s back.
nlohmann::json fit_settings_json(const FitSettings& settings);

// How the settings open the dataset (the decoding of integer files, what the channels are).
DatasetOptions dataset_options(const FitSettings& settings);
// Checks the levels against a dataset of width x height texels (OptionError naming the field).
void check_fit_levels(const FitSettings& settings, uint32_t width, uint32_t height);

}  // namespace btf
