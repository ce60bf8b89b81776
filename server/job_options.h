// A job's options: the JSON object of POST /v1/jobs ("options") mapped onto what btf-fit's options
// set (btf::FitOptions, the level store's options, decoding, the model's precision and the scene's
// directions). Defaults are those of the library's structs; nothing here changes how a fit runs.
#pragma once

#include <cstdint>

#include <nlohmann/json.hpp>

#include "fitter.h"
#include "image.h"
#include "level_store.h"
#include "precision.h"

namespace btf::server {

struct JobSpec {
    FitOptions fit;              // checkpoint, resume and weights are the worker's to set
    StoreOptions store;          // precision, tile_size
    Decode decode = Decode::stored;
    Precision model_precision = Precision::fp32;
    double max_light_angle = 90, max_view_angle = 90;  // degrees from the normal (scene_weights.h)
};

// Reads an options object; every field is optional. Throws HttpError 400 "invalid_option" naming the
// field ("options.lobes") for an unknown field, a value of the wrong type or out of its range.
JobSpec parse_job_options(const nlohmann::json& options);
// Every field with its value: parse_job_options(job_options_json(s)) gives s back.
nlohmann::json job_options_json(const JobSpec& spec);
// Checks the levels against a dataset of width x height texels (HttpError 400 naming the field).
void check_job_levels(const JobSpec& spec, uint32_t width, uint32_t height);

}  // namespace btf::server
