#include "data/dataset_description.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>

#include "base/error.h"
#include "data/ubo2014_btf.h"

namespace btf {
namespace {

DatasetDescription::Directions theta_range(const DirectionSet& set) {
    DatasetDescription::Directions d{std::numeric_limits<double>::max(), 0.0};
    for (std::size_t i = 0; i < set.size(); ++i) {
        const double theta = angles_from_direction(set[i]).theta_deg;
        d.theta_min_deg = std::min(d.theta_min_deg, theta);
        d.theta_max_deg = std::max(d.theta_max_deg, theta);
    }
    if (set.size() == 0) d.theta_min_deg = 0;
    return d;
}

std::string layout_of(const Dataset& dataset) {
    const bool zip = dataset.path().extension() == ".zip";
    if (dataset.format() == DatasetFormat::bonn) return zip ? "bonn zip" : "bonn folder";
    if (dataset.format() == DatasetFormat::ubo2014) return "ubo2014 btf";
    if (dataset.path().extension() == ".json") return "manifest";
    return zip ? "manifest zip" : "manifest folder";
}

// Per-thread sums, merged at the end.
struct Tally {
    std::array<double, 3> min{}, max{}, sum{};
    std::size_t values = 0, saturated = 0, zeros = 0;
    Tally() {
        min.fill(std::numeric_limits<double>::max());
        max.fill(std::numeric_limits<double>::lowest());
    }
    void merge(const Tally& o) {
        for (std::size_t c = 0; c < 3; ++c) {
            min[c] = std::min(min[c], o.min[c]);
            max[c] = std::max(max[c], o.max[c]);
            sum[c] += o.sum[c];
        }
        values += o.values, saturated += o.saturated, zeros += o.zeros;
    }
};

std::string percent(double fraction) {
    char text[32];
    if (fraction == 0) return "0%";
    std::snprintf(text, sizeof text, fraction < 0.0001 ? "%.4f%%" : "%.2f%%", 100.0 * fraction);
    return text;
}

}  // namespace

DatasetDescription describe_dataset(const Dataset& dataset, unsigned threads, const std::function<void(std::size_t, std::size_t)>& progress,
                                    const std::function<bool()>& cancelled) {
    DatasetDescription d;
    d.name = dataset.name();
    d.layout = layout_of(dataset);
    d.width = dataset.width(), d.height = dataset.height();
    d.images = dataset.sample_count(), d.lights = dataset.lights().size(), d.views = dataset.views().size();
    d.grid = dataset.is_grid();
    d.first_image = dataset.image_header(0);
    d.decode = dataset.decode() == Decode::srgb ? "srgb" : "stored";
    d.colours_chosen = dataset.colours() != Colours::automatic;
    d.colours = dataset.colours() == Colours::xyz || (!d.colours_chosen && d.first_image.xyz) ? "xyz" : "rgb";
    d.light_directions = theta_range(dataset.lights());
    d.view_directions = theta_range(dataset.views());

    // A stored integer value at its maximum decodes to 1 (stored) or 1 (sRGB's curve keeps 1), then
    // is divided by the image's intensity: clipped where value * intensity reaches 1.
    const bool integer = d.first_image.integer();
    std::mutex mutex;
    std::size_t done = 0;
    Tally total;
    if (const Ubo2014File* file = dataset.ubo2014()) d.format_notes = file->describe();
    dataset.read_images(0, dataset.sample_count(), threads, cancelled, [&](std::size_t s, const Image& image) {
        if (cancelled && cancelled()) throw Cancelled();
        const Vec3& intensity = dataset.samples()[s].intensity;
        Tally mine;
        for (std::size_t i = 0; i < image.pixels.size(); ++i) {
            const std::size_t c = i % 3;
            const double v = image.pixels[i];
            mine.min[c] = std::min(mine.min[c], v);
            mine.max[c] = std::max(mine.max[c], v);
            mine.sum[c] += v;
            if (v == 0) ++mine.zeros;
            else if (integer && v * intensity[int(c)] >= 1.0 - 1e-6) ++mine.saturated;
        }
        mine.values = image.pixels.size();
        std::lock_guard lock(mutex);
        total.merge(mine);
        ++done;
        if (progress) progress(done, dataset.sample_count());
    });

    const double per_channel = double(total.values / 3);
    for (std::size_t c = 0; c < 3; ++c) d.channels[c] = {total.min[c], total.max[c], total.sum[c] / per_channel};
    d.saturated_fraction = double(total.saturated) / double(total.values);
    d.zero_fraction = double(total.zeros) / double(total.values);
    return d;
}

std::string describe_text(const DatasetDescription& d) {
    auto angle = [](double deg) { return cat(std::round(deg * 10) / 10.0); };
    std::string out;
    out += cat("dataset  ", d.name, ": ", d.layout, ", ", d.width, "x", d.height, " texels, ", d.images, " images",
               d.grid ? cat(" (every pair of ", d.lights, " lights x ", d.views, " views)") : cat(" (", d.lights, " lights, ", d.views, " views, not a full grid)"),
               "\n");
    for (const std::string& note : d.format_notes) out += cat("format   ", note, "\n");
    out += cat("images   ", d.first_image.pixel_type, ", ", d.first_image.channels, " channel", d.first_image.channels == 1 ? "" : "s",
               ", colour space ", d.first_image.colour_space.empty() ? "not stated" : "\"" + d.first_image.colour_space + "\" (as OpenImageIO reads the file)",
               d.first_image.integer() ? cat("; decoded as ", d.decode == "srgb" ? "sRGB to linear (--srgb)" : "stored values / maximum (--srgb: from sRGB)") : std::string(),
               d.colours == "xyz" ? "; read as CIE XYZ, converted to linear sRGB (Rec. 709 primaries, D65)" : "; read as RGB",
               d.colours_chosen ? " (--color-space)" : d.colours == "xyz" ? " (the file says so)" : "",
               "\n");
    auto directions = [](std::size_t n) { return cat(n, n == 1 ? " direction" : " directions"); };
    out += cat("lights   ", directions(d.lights), ", theta ", angle(d.light_directions.theta_min_deg), " to ", angle(d.light_directions.theta_max_deg), " degrees\n");
    out += cat("views    ", directions(d.views), ", theta ", angle(d.view_directions.theta_min_deg), " to ", angle(d.view_directions.theta_max_deg), " degrees\n");
    const char* names[3] = {"R", "G", "B"};
    out += "values  ";
    for (std::size_t c = 0; c < 3; ++c) {
        char line[128];
        std::snprintf(line, sizeof line, " %s %.4g..%.4g (mean %.4g)%s", names[c], d.channels[c].min, d.channels[c].max, d.channels[c].mean,
                      c < 2 ? ";" : "");
        out += line;
    }
    out += "\n";
    out += cat("clipped  ", d.first_image.integer() ? percent(d.saturated_fraction) + " of values at the format's maximum" : std::string("- (a float format)"),
               ", ", percent(d.zero_fraction), " exactly 0\n");
    return out;
}

nlohmann::json describe_json(const DatasetDescription& d) {
    nlohmann::json channels = nlohmann::json::object();
    const char* names[3] = {"r", "g", "b"};
    for (std::size_t c = 0; c < 3; ++c) channels[names[c]] = {{"min", d.channels[c].min}, {"max", d.channels[c].max}, {"mean", d.channels[c].mean}};
    return {{"name", d.name},
            {"layout", d.layout},
            {"format_notes", d.format_notes},
            {"width", d.width},
            {"height", d.height},
            {"images", d.images},
            {"lights", d.lights},
            {"views", d.views},
            {"grid", d.grid},
            {"pixel_type", d.first_image.pixel_type},
            {"image_channels", d.first_image.channels},
            {"colour_space", d.first_image.colour_space},
            {"decode", d.decode},
            {"colours", d.colours},
            {"light_theta_deg", {d.light_directions.theta_min_deg, d.light_directions.theta_max_deg}},
            {"view_theta_deg", {d.view_directions.theta_min_deg, d.view_directions.theta_max_deg}},
            {"values", channels},
            {"saturated_fraction", d.saturated_fraction},
            {"zero_fraction", d.zero_fraction}};
}

}  // namespace btf
