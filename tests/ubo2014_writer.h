// A writer of small UBO2014 .btf files in the real layout (docs/formats/ubo2014-btf.md), for the
// reader's tests and the cross-check with btf-extractor: no such file can be downloaded here.
//
// The factors are random (seeded) and shaped so that the decoded values are plausible radiances for
// the colour model (positive, mostly in [0, 1]). The expected values are computed in double from the
// factors as stored (rounded to the file's scalar type), with the colour conversions written out
// here from btflib's undecorrelate.m, independently of the reader.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace btf::test {

struct Ubo2014Spec {
    std::string signature = "DFMF08FCR";  // DFMF08FC[R], FMF12FCE[R], FMF06FC[R]
    uint32_t width = 5, height = 4;
    std::vector<std::pair<float, float>> lights, views;  // (theta, phi) in radians; empty: 3 each
    uint32_t meta_version = 4;
    bool cosine_in_file = true;
    std::vector<std::string> channel_names = {"R", "G", "B"};
    uint32_t rotations = 0;      // with an 'R' signature
    unsigned scalar_bytes = 2;   // 2, 4, 8
    int colour_model = 0;        // DFMF
    std::array<float, 3> colour_mean{0.05f, 0.1f, 0.15f};
    std::array<float, 9> colour_matrix{0.9f, 0.05f, 0.0f, 0.1f, 0.8f, 0.1f, 0.0f, 0.1f, 0.95f};
    uint8_t fmf_header_version = 2;  // FMF12FCE: 1 adds the range reduction, 2 the height map
    bool log_values = false;         // FMF12FCE's range reduction
    uint32_t height_map_width = 0, height_map_height = 0;
    bool spatial_first = false;              // DFMF stored as btflib's other orientation
    std::vector<uint32_t> components{3, 2, 1};  // DFMF: per channel; FMF: the first
    uint64_t seed = 1;
};

struct Ubo2014Written {
    // Per factor (DFMF: a channel; FMF: one), row-major with K columns, as stored.
    std::vector<std::vector<double>> angular, spatial;
    std::vector<uint32_t> components;
    // Every field's name (the reader's wording) and byte offset, in file order.
    std::vector<std::pair<std::string, uint64_t>> fields;
    uint64_t bytes = 0;
};

// Writes the file; throws std::runtime_error when it cannot.
Ubo2014Written write_ubo2014(const Ubo2014Spec& spec, const std::filesystem::path& file);
// The spec with its default directions filled in (the ones write_ubo2014 writes).
Ubo2014Spec with_default_directions(Ubo2014Spec spec);
// What a reader must give for `sample` (view * lights + light): width * height * 3 values, RGB,
// row-major from the file's row 0, cosine of the light angle included.
std::vector<double> ubo2014_expected_image(const Ubo2014Spec& spec, const Ubo2014Written& written, std::size_t sample);

}  // namespace btf::test
