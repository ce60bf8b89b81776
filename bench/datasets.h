// The benchmark's datasets, named in a matrix (bench/matrices/*.json) by a small JSON spec and made
// on demand in a cache folder, once (each is written beside its final name and renamed into place, so
// an interrupted preparation leaves nothing half-written behind):
//
//   {"kind": "synth", "preset": "corduroy", "size": 16, "view_step": 1, "seed": 1}
//       btf-synth's material (synth.h) under the 81 Bonn lights and every view_step-th Bonn view, 8-bit PNG.
//   {"kind": "ubo2003", "material": "corduroy", "crop": [64, 64, 32, 32]}   or  "size": 32
//       a decoded Bonn material of ../shared/data/ubo2003-pca, by the shared decoder
//       (ubo2003_pca_decode.py --crop X Y W H | --size N): a window at full resolution, or the whole
//       texture box-filtered.
//   {"kind": "diligent-ball", "crop": [39, 39, 64, 64]}
//       the DiLiGenT ball (96 lights, one view), cropped, divided by the light intensities, as float
//       EXR with a manifest.
//   {"kind": "stress", "pattern": "constant", "size": 8}
//       pathological data (stress_patterns()), float EXR with a manifest.
//
// A dataset whose source is absent (no shared data) is not an error: prepare_dataset says why in
// PreparedDataset::unavailable, and the driver records the rows it skipped.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace btf::bench {

struct DataSources {
    std::filesystem::path cache;        // where prepared datasets are kept
    std::filesystem::path shared_data;  // ../shared/data
    std::filesystem::path decoder;      // ubo2003_pca_decode.py
    std::string python = "/usr/bin/python3";
};

struct PreparedDataset {
    std::string name;
    nlohmann::json spec;
    std::string kind;
    std::filesystem::path path;   // what Dataset::open takes (a folder or a manifest)
    std::string description;      // one line for the results
    std::string unavailable;      // non-empty: why the dataset could not be made (rows are skipped)
    double prepare_seconds = 0;   // 0 when it was already in the cache
};

PreparedDataset prepare_dataset(const std::string& name, const nlohmann::json& spec, const DataSources& sources);

// The stress patterns: "constant", "black", "saturated", "bright-texel", "hdr", "sharp-specular", "sparse".
const std::vector<std::string>& stress_patterns();

}  // namespace btf::bench
