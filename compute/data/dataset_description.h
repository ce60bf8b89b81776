// What a dataset holds, found without building anything (btf-ingest --describe): its layout, its
// images as stored, its directions, and its values over every image (range, mean, the share at
// the format's maximum, which is light the capture clipped). The first thing to run on a new capture.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/dataset.h"

namespace btf {

struct DatasetDescription {
    // layout: "bonn folder", "bonn zip", "manifest folder", "manifest zip", "manifest", "ubo2014 btf"
    std::string name, layout;
    std::vector<std::string> format_notes;  // what a single-file format says of itself (a .btf's variant, scalars, colour model)
    uint32_t width = 0, height = 0;
    std::size_t images = 0, lights = 0, views = 0;
    bool grid = false;        // every (light, view) pair exactly once
    ImageHeader first_image;  // its stored pixel type and colour space
    std::string decode;       // "stored" or "srgb": how 8/16-bit values become the fit's
    std::string colours;      // "rgb" or "xyz": what the channels are read as (xyz: converted to linear sRGB)
    bool colours_chosen = false;  // by the option, not by what the first file says
    struct Directions {
        double theta_min_deg = 0, theta_max_deg = 0;
    } light_directions, view_directions;
    // Over every pixel of every image, after the decode and the division by each image's intensity.
    struct Channel {
        double min = 0, max = 0, mean = 0;
    };
    std::array<Channel, 3> channels;  // R, G, B
    // Integer formats: the share of values at the format's maximum (clipped); 0 for float formats.
    double saturated_fraction = 0;
    double zero_fraction = 0;  // values exactly 0 (black, or clipped below)
};

// Reads every image (on `threads` threads, 0: one per core); `progress(done, total)` after each,
// `cancelled` polled in between and while each is read (btf::Cancelled). Throws btf::Error naming
// the image that cannot be read.
DatasetDescription describe_dataset(const Dataset& dataset, unsigned threads = 0,
                                    const std::function<void(std::size_t, std::size_t)>& progress = {},
                                    const std::function<bool()>& cancelled = {});

// For people: a few aligned lines ("dataset", "images", "lights", "views", "values", "clipped").
std::string describe_text(const DatasetDescription& d);
// For tools: the same as one JSON object.
nlohmann::json describe_json(const DatasetDescription& d);

}  // namespace btf
