#include "report/fit_report.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <numbers>
#include <sstream>

#include "base/durable_file.h"
#include "base/error.h"
#include "image/image.h"
#include "model/srbf_model.h"
#include "report/rendered_error.h"

namespace btf {
namespace fs = std::filesystem;

namespace {

// ---- SVG ----
// The plot is written as SVG text by hand: Debian's C++ packages that we build against have no
// plotting library, and a line plot with axes and a legend needs only a few dozen elements.

std::string xml_escape(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    for (const char c : s) {
        switch (c) {
            case '&': out += "&amp;"; break;
            case '<': out += "&lt;"; break;
            case '>': out += "&gt;"; break;
            case '"': out += "&quot;"; break;
            case '\'': out += "&apos;"; break;
            default: out += c;
        }
    }
    return out;
}

// A tick label: up to 4 significant digits, no trailing zeros (%g).
std::string label_of(double v) {
    std::ostringstream out;
    out.precision(4);
    out << v;
    return out.str();
}

// A coordinate with two decimals.
std::string coord(double v) {
    std::ostringstream out;
    out.setf(std::ios::fixed);
    out.precision(2);
    out << v;
    return out.str();
}

// 1, 2 or 5 times a power of ten, so that `range` spans about `target` steps.
double nice_step(double range, double target) {
    const double raw = range / target;
    const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
    const double norm = raw / magnitude;
    const double step = norm < 1.5 ? 1.0 : norm < 3.0 ? 2.0 : norm < 7.0 ? 5.0 : 10.0;
    return step * magnitude;
}

// The largest 1, 2 or 5 times a power of ten at or below v (v > 0), and the smallest at or above.
double nice_below(double v) {
    const double base = std::pow(10.0, std::floor(std::log10(v) + 1e-12));
    for (const double m : {5.0, 2.0, 1.0})
        if (m * base <= v * (1 + 1e-9)) return m * base;
    return base / 2;
}
double nice_above(double v) {
    const double base = std::pow(10.0, std::floor(std::log10(v) - 1e-12));
    for (const double m : {1.0, 2.0, 5.0, 10.0})
        if (m * base >= v * (1 - 1e-9)) return m * base;
    return 20 * base;
}

bool plottable(double x, double y) { return std::isfinite(x) && std::isfinite(y) && y > 0; }

// Tableau 10: distinguishable on white, also for most colour-blind readers.
constexpr std::array<const char*, 10> kPalette = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                                  "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"};

// ---- representative samples ----

double squared_distance(const Vec3& a, const Vec3& b) {
    const Vec3 d = a - b;
    return glm::dot(d, d);
}

}  // namespace

void write_convergence_svg(const fs::path& file, std::span<const ConvergenceSeries> series, std::string_view title,
                           const ConvergencePlotOptions& options) {
    const std::string where = file.string();
    require(!series.empty(), where, ": no series to plot");
    double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
    double y_min = x_min, y_max = -x_min;
    for (std::size_t i = 0; i < series.size(); ++i) {
        const ConvergenceSeries& s = series[i];
        require(s.x.size() == s.y.size(), where, ": series ", i, " (\"", s.label, "\") has ", s.x.size(), " x values but ",
                s.y.size(), " y values");
        require(!s.x.empty(), where, ": series ", i, " (\"", s.label, "\") has no points");
        for (std::size_t p = 0; p < s.x.size(); ++p) {
            if (!plottable(s.x[p], s.y[p])) continue;
            x_min = std::min(x_min, s.x[p]), x_max = std::max(x_max, s.x[p]);
            y_min = std::min(y_min, s.y[p]), y_max = std::max(y_max, s.y[p]);
        }
    }
    require(std::isfinite(x_min), where, ": no point to plot (the y values must be positive and finite for a log axis)");

    // Axes: x linear over whole steps, y logarithmic between 1, 2 or 5 times powers of ten.
    if (x_max - x_min <= 0) x_min -= 1, x_max += 1;
    const double x_step = nice_step(x_max - x_min, 6);
    const double x0 = std::floor(x_min / x_step) * x_step, x1 = std::ceil(x_max / x_step) * x_step;
    const long x_ticks = std::lround((x1 - x0) / x_step);
    double y_lo = nice_below(y_min), y_hi = nice_above(y_max);
    if (y_hi <= y_lo * (1 + 1e-9)) y_lo = nice_below(y_lo * 0.999), y_hi = nice_above(y_hi * 1.001);
    const double d0 = std::log10(y_lo), d1 = std::log10(y_hi);
    const double span = d1 - d0;  // decades shown

    constexpr double kWidth = 760, kHeight = 460, kLeft = 80, kRight = 210, kTop = 50, kBottom = 60;
    constexpr double kPlotW = kWidth - kLeft - kRight, kPlotH = kHeight - kTop - kBottom;
    auto px = [&](double x) { return kLeft + (x - x0) / (x1 - x0) * kPlotW; };
    auto py = [&](double y) { return kTop + kPlotH - (std::log10(y) - d0) / span * kPlotH; };

    std::ostringstream svg;
    svg << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        << "<!-- Convergence plot written by the BTF fitting service (compute/report/fit_report.cpp), hand-written SVG. -->\n"
        << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << kWidth << "\" height=\"" << kHeight
        << "\" viewBox=\"0 0 " << kWidth << " " << kHeight << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
        << "<rect x=\"0\" y=\"0\" width=\"" << kWidth << "\" height=\"" << kHeight << "\" fill=\"white\"/>\n"
        << "<text x=\"" << coord(kLeft + kPlotW / 2) << "\" y=\"28\" text-anchor=\"middle\" font-size=\"16\">"
        << xml_escape(title) << "</text>\n";

    // Grid and ticks.
    std::ostringstream grid, ticks;
    for (long i = 0; i <= x_ticks; ++i) {
        double x = x0 + static_cast<double>(i) * x_step;
        if (std::abs(x) < 1e-9 * x_step) x = 0;
        const std::string p = coord(px(x));
        grid << "<line x1=\"" << p << "\" y1=\"" << coord(kTop) << "\" x2=\"" << p << "\" y2=\"" << coord(kTop + kPlotH)
             << "\"/>\n";
        ticks << "<line x1=\"" << p << "\" y1=\"" << coord(kTop + kPlotH) << "\" x2=\"" << p << "\" y2=\""
              << coord(kTop + kPlotH + 5) << "\"/>\n"
              << "<text x=\"" << p << "\" y=\"" << coord(kTop + kPlotH + 19) << "\" text-anchor=\"middle\">"
              << label_of(x) << "</text>\n";
    }
    // Powers of ten labelled (at most about 8); over at most 2 decades also 2 and 5 times them, and
    // over at most 4 decades the other multiples ticked.
    const long first_decade = std::lround(std::floor(d0 + 1e-9)), last_decade = std::lround(std::ceil(d1 - 1e-9));
    const long label_every = std::max(1L, (last_decade - first_decade + 7) / 8);
    for (long d = first_decade; d <= last_decade; ++d) {
        const double base = std::pow(10.0, static_cast<double>(d));
        for (int m = 1; m <= 9; ++m) {
            if (m > 1 && span > 4) break;
            const double y = base * m;
            if (y < y_lo * (1 - 1e-9) || y > y_hi * (1 + 1e-9)) continue;
            const bool labelled = m == 1 ? (d - first_decade) % label_every == 0 : span <= 2 + 1e-9 && (m == 2 || m == 5);
            const std::string p = coord(py(y));
            if (m == 1 || labelled)
                grid << "<line x1=\"" << coord(kLeft) << "\" y1=\"" << p << "\" x2=\"" << coord(kLeft + kPlotW)
                     << "\" y2=\"" << p << "\"/>\n";
            ticks << "<line x1=\"" << coord(kLeft - (m == 1 ? 5 : 3)) << "\" y1=\"" << p << "\" x2=\"" << coord(kLeft)
                  << "\" y2=\"" << p << "\"/>\n";
            if (labelled)
                ticks << "<text x=\"" << coord(kLeft - 8) << "\" y=\"" << coord(py(y) + 4) << "\" text-anchor=\"end\">"
                      << label_of(y) << "</text>\n";
        }
    }
    svg << "<g stroke=\"#e0e0e0\" stroke-width=\"1\">\n" << grid.str() << "</g>\n"
        << "<rect x=\"" << coord(kLeft) << "\" y=\"" << coord(kTop) << "\" width=\"" << coord(kPlotW) << "\" height=\""
        << coord(kPlotH) << "\" fill=\"none\" stroke=\"black\"/>\n"
        << "<g stroke=\"black\">\n" << ticks.str() << "</g>\n"
        << "<text x=\"" << coord(kLeft + kPlotW / 2) << "\" y=\"" << coord(kHeight - 14) << "\" text-anchor=\"middle\">"
        << xml_escape(options.x_label) << "</text>\n"
        << "<text x=\"18\" y=\"" << coord(kTop + kPlotH / 2) << "\" text-anchor=\"middle\" transform=\"rotate(-90 18 "
        << coord(kTop + kPlotH / 2) << ")\">" << xml_escape(options.y_label) << " (log scale)</text>\n";

    // One polyline per series (a lone point also gets a marker, as a polyline of one point shows nothing).
    svg << "<g fill=\"none\" stroke-width=\"1.5\" stroke-linejoin=\"round\">\n";
    for (std::size_t i = 0; i < series.size(); ++i) {
        const ConvergenceSeries& s = series[i];
        const char* colour = kPalette[i % kPalette.size()];
        std::ostringstream points;
        std::size_t shown = 0;
        for (std::size_t p = 0; p < s.x.size(); ++p) {
            if (!plottable(s.x[p], s.y[p])) continue;
            points << (shown++ ? " " : "") << coord(px(s.x[p])) << "," << coord(py(s.y[p]));
        }
        svg << "<polyline stroke=\"" << colour << "\" points=\"" << points.str() << "\"/>\n";
        if (shown == 1)
            for (std::size_t p = 0; p < s.x.size(); ++p)
                if (plottable(s.x[p], s.y[p]))
                    svg << "<circle cx=\"" << coord(px(s.x[p])) << "\" cy=\"" << coord(py(s.y[p])) << "\" r=\"3\" fill=\""
                        << colour << "\" stroke=\"none\"/>\n";
    }
    svg << "</g>\n";

    // Legend, right of the plot.
    svg << "<g>\n";
    for (std::size_t i = 0; i < series.size(); ++i) {
        const double y = kTop + 10 + 20 * static_cast<double>(i);
        const double lx = kLeft + kPlotW + 15;
        svg << "<line x1=\"" << coord(lx) << "\" y1=\"" << coord(y) << "\" x2=\"" << coord(lx + 25) << "\" y2=\""
            << coord(y) << "\" stroke=\"" << kPalette[i % kPalette.size()] << "\" stroke-width=\"2\"/>\n"
            << "<text x=\"" << coord(lx + 32) << "\" y=\"" << coord(y + 4) << "\">" << xml_escape(series[i].label)
            << "</text>\n";
    }
    svg << "</g>\n</svg>\n";
    write_file_durably(file, svg.str());
}

namespace {

// What white is in the comparison PNGs: 1 while the measured values stay within [0, 1], else their
// 99.9th percentile (an HDR capture: a few specular texels may clip, the rest keeps its contrast).
double display_range(const std::vector<Image>& measured) {
    std::vector<float> values;
    for (const Image& image : measured) values.insert(values.end(), image.pixels.begin(), image.pixels.end());
    if (values.empty()) return 1;
    const auto top = values.begin() + static_cast<std::ptrdiff_t>(static_cast<double>(values.size() - 1) * 0.999);
    std::nth_element(values.begin(), top, values.end());
    return std::max(1.0, static_cast<double>(*top));
}

// The image times `factor` (of the absolute values where `absolute`), for an 8-bit file.
Image scaled(const Image& image, double factor, bool absolute) {
    Image out = image;
    for (float& v : out.pixels) v = static_cast<float>((absolute ? std::abs(static_cast<double>(v)) : static_cast<double>(v)) * factor);
    return out;
}

}  // namespace

ComparisonReport write_comparison_images(const fs::path& dir, const LevelStore& store, const ModelFile& model,
                                         std::size_t model_level_index, std::span<const std::size_t> sample_indices,
                                         const ComparisonOptions& options) {
    const ModelShape& shape = model.shape;
    shape.validate();
    require(model_level_index < model.levels.size(), "comparison images: model level index ", model_level_index,
            " is out of range (the model has ", model.levels.size(), " levels)");
    const ModelLevel& level = model.levels[model_level_index];
    const std::size_t store_level = std::size_t{model.first_level} + model_level_index;
    require(store_level < store.level_count(), "comparison images: model level ", model_level_index, " is dataset level ",
            store_level, " (first_level ", model.first_level, " + ", model_level_index, "), but the store ",
            store.dir().string(), " has levels 0 to ", store.level_count() - 1);
    const LevelSize size = store.level_size(store_level);
    require(size.width == level.width && size.height == level.height, "comparison images: model level ",
            model_level_index, " is ", level.width, "x", level.height, " but store level ", store_level, " is ",
            size.width, "x", size.height);
    require(store.channels() == 3, "comparison images: the store has ", store.channels(), " channels, not RGB");
    const std::size_t texels = size.texel_count();
    const std::size_t plane_count = model_plane_count(shape);
    require(level.planes.size() == plane_count * texels * 4, "comparison images: model level ", model_level_index,
            " holds ", level.planes.size(), " values, ", shape.describe(), " at ", level.width, "x", level.height,
            " needs ", plane_count * texels * 4);
    for (std::size_t i = 0; i < level.planes.size(); ++i)
        require(std::isfinite(level.planes[i]), "comparison images: model level ", model_level_index, " value ", i,
                " is not finite");
    const double scale = options.error_full_scale;
    require(std::isfinite(scale) && scale > 0, "comparison images: error_full_scale must be positive and finite, got ",
            scale);
    for (std::size_t k = 0; k < sample_indices.size(); ++k) {
        const std::size_t s = sample_indices[k];
        require(s < store.sample_count(), "comparison images: sample index ", s, " is out of range (the store has ",
                store.sample_count(), " samples)");
        for (std::size_t e = 0; e < k; ++e)
            require(sample_indices[e] != s, "comparison images: sample index ", s, " is listed twice");
    }
    if (fs::exists(dir)) require(fs::is_directory(dir), dir.string(), ": exists and is not a folder");
    std::error_code ec;
    fs::create_directories(dir, ec);
    require(!ec, dir.string(), ": cannot create the folder (", ec.message(), ")");

    ComparisonReport report;
    report.store_level = store_level;
    report.width = size.width, report.height = size.height;
    report.error_full_scale = scale;
    const std::size_t n = sample_indices.size();
    if (n == 0) return report;

    // One pass over the level: each texel's data read once, its parameters decoded once.
    std::vector<Image> measured(n, Image(size.width, size.height, 3)), predicted = measured, error = measured;
    std::vector<double> squared(n, 0.0), max_abs(n, 0.0);
    std::vector<float> texel(store.values_per_texel());
    std::vector<float> texel_planes(plane_count * 4);
    const auto lights = store.sample_lights(), views = store.sample_views();
    for (uint32_t y = 0; y < size.height; ++y)
        for (uint32_t x = 0; x < size.width; ++x) {
            store.read_texel(store_level, x, y, texel);
            const std::size_t t = std::size_t{y} * size.width + x;
            for (std::size_t p = 0; p < plane_count; ++p)
                std::copy_n(level.planes.begin() + static_cast<std::ptrdiff_t>((p * texels + t) * 4), 4,
                            texel_planes.begin() + static_cast<std::ptrdiff_t>(p * 4));
            const std::vector<double> params = planes_to_params(shape, texel_planes, 1);
            for (std::size_t k = 0; k < n; ++k) {
                const std::size_t s = sample_indices[k];
                const auto rgb = srbf_predict(shape, params.data(), lights[s], views[s]);
                for (uint32_t c = 0; c < 3; ++c) {
                    const float m = texel[s * 3 + c];
                    const double d = rgb[c] - static_cast<double>(m);
                    measured[k].at(x, y, c) = m;
                    predicted[k].at(x, y, c) = static_cast<float>(rgb[c]);
                    error[k].at(x, y, c) = static_cast<float>(d);
                    squared[k] += d * d;
                    max_abs[k] = std::max(max_abs[k], std::abs(d));
                }
            }
        }

    report.display_range = display_range(measured);
    std::vector<fs::path> written;
    auto write = [&](const fs::path& file, const Image& image, PixelFormat format) {
        write_image(file, image, format);
        written.push_back(file);
    };
    try {
        for (std::size_t k = 0; k < n; ++k) {
            SampleComparison c;
            c.sample = sample_indices[k];
            c.light = lights[c.sample], c.view = views[c.sample];
            const std::string stem = cat("sample_", c.sample, "_");
            c.measured = dir / (stem + "measured.png");
            c.model = dir / (stem + "model.png");
            c.error = dir / (stem + "error.png");
            c.measured_exr = dir / (stem + "measured.exr");
            c.model_exr = dir / (stem + "model.exr");
            c.error_exr = dir / (stem + "error.exr");
            write(c.measured_exr, measured[k], PixelFormat::float32);
            write(c.model_exr, predicted[k], PixelFormat::float32);
            write(c.error_exr, error[k], PixelFormat::float32);
            write(c.measured, scaled(measured[k], 1 / report.display_range, false), PixelFormat::uint8);
            write(c.model, scaled(predicted[k], 1 / report.display_range, false), PixelFormat::uint8);
            write(c.error, scaled(error[k], 1 / (scale * report.display_range), true), PixelFormat::uint8);
            c.rms = std::sqrt(squared[k] / static_cast<double>(texels * 3));
            c.max_abs_error = max_abs[k];
            report.samples.push_back(std::move(c));
        }
    } catch (...) {
        for (const fs::path& f : written) {
            std::error_code ignored;
            fs::remove(f, ignored);
        }
        throw;
    }
    return report;
}

nlohmann::json comparison_json(const ComparisonReport& report) {
    auto vec = [](const Vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
    nlohmann::json samples = nlohmann::json::array();
    for (const SampleComparison& c : report.samples)
        samples.push_back({{"sample", c.sample},
                           {"light", vec(c.light)},
                           {"view", vec(c.view)},
                           {"measured", c.measured.filename().string()},
                           {"model", c.model.filename().string()},
                           {"error", c.error.filename().string()},
                           {"measured_exr", c.measured_exr.filename().string()},
                           {"model_exr", c.model_exr.filename().string()},
                           {"error_exr", c.error_exr.filename().string()},
                           {"rms", c.rms},
                           {"max_abs_error", c.max_abs_error}});
    return {{"store_level", report.store_level},
            {"width", report.width},
            {"height", report.height},
            {"error_full_scale", report.error_full_scale},
            {"display_range", report.display_range},
            {"samples", samples}};
}

std::vector<std::size_t> representative_samples(std::span<const Vec3> lights, std::span<const Vec3> views,
                                                std::size_t count) {
    require(lights.size() == views.size(), "representative samples: ", lights.size(), " lights but ", views.size(),
            " views");
    const std::size_t n = lights.size();
    count = std::min(count, n);
    std::vector<std::size_t> chosen;
    std::vector<char> taken(n, 0);
    // The unchosen sample with the lowest score (ties: the lower index).
    auto pick = [&](auto score) {
        std::size_t best = n;
        double best_score = std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i < n; ++i) {
            if (taken[i]) continue;
            const double v = score(lights[i], views[i]);
            if (v < best_score || best == n) best = i, best_score = v;
        }
        if (best < n) taken[best] = 1, chosen.push_back(best);
    };
    const double cos45 = std::numbers::sqrt2 / 2;
    auto mirror = [](const Vec3& l) { return Vec3(-l.x, -l.y, l.z); };
    // |cos| of the azimuth difference; 1 where either direction is (nearly) the normal.
    auto azimuth_cos = [](const Vec3& l, const Vec3& v) {
        const double nl = std::hypot(l.x, l.y), nv = std::hypot(v.x, v.y);
        return nl < 1e-9 || nv < 1e-9 ? 1.0 : std::abs(l.x * v.x + l.y * v.y) / (nl * nv);
    };
    const std::array<std::function<double(const Vec3&, const Vec3&)>, 4> criteria = {
        // near-normal
        [](const Vec3& l, const Vec3& v) { return (1 - l.z) + (1 - v.z); },
        // mirror-like, light preferably near 45 degrees
        [&](const Vec3& l, const Vec3& v) {
            return squared_distance(v, mirror(l)) + 0.1 * (l.z - cos45) * (l.z - cos45);
        },
        // grazing, preferably 90 degrees apart in azimuth (neither mirror nor back-scatter)
        [&](const Vec3& l, const Vec3& v) { return l.z + v.z + 0.01 * azimuth_cos(l, v); },
        // back-scatter (view at the light), light preferably near 45 degrees
        [&](const Vec3& l, const Vec3& v) { return squared_distance(v, l) + 0.1 * (l.z - cos45) * (l.z - cos45); },
    };
    for (const auto& criterion : criteria) {
        if (chosen.size() >= count) break;
        pick(criterion);
    }
    // Then farthest-point sampling in (light, view).
    std::vector<double> nearest(n, std::numeric_limits<double>::infinity());
    auto update = [&](std::size_t c) {
        for (std::size_t i = 0; i < n; ++i)
            nearest[i] = std::min(nearest[i], squared_distance(lights[i], lights[c]) + squared_distance(views[i], views[c]));
    };
    for (const std::size_t c : chosen) update(c);
    while (chosen.size() < count) {
        std::size_t best = n;
        for (std::size_t i = 0; i < n; ++i)
            if (!taken[i] && (best == n || nearest[i] > nearest[best])) best = i;
        taken[best] = 1;
        chosen.push_back(best);
        update(best);
    }
    return chosen;
}

std::vector<std::size_t> representative_samples(const LevelStore& store, std::size_t count) {
    return representative_samples(store.sample_lights(), store.sample_views(), count);
}

std::filesystem::path fit_report_file(const std::filesystem::path& model_file) {
    return model_file.string() + ".report.json";
}

std::filesystem::path fit_report_dir(const std::filesystem::path& model_file) { return model_file.string() + ".report"; }

nlohmann::json level_report_json(const LevelReport& r, bool with_holdout) {
    nlohmann::json terminations = nlohmann::json::object();
    for (std::size_t k = 0; k < kTerminationKinds; ++k)
        if (r.terminations[k]) terminations[std::string(termination_name(Termination(k)))] = r.terminations[k];
    nlohmann::json j = {{"level", r.level},
                        {"width", r.width},
                        {"height", r.height},
                        {"rms", r.rms},
                        {"seconds", r.seconds},
                        {"evaluations", r.evaluations},
                        {"mean_iterations", r.mean_iterations},
                        {"halfway_texels", r.halfway_texels},
                        {"stages",
                         {{"uploads", r.stages.uploads},
                          {"objective", r.stages.objective},
                          {"gram", r.stages.gram},
                          {"amplitude_solves", r.stages.amplitude_solves},
                          {"other", r.stages.other}}},
                        {"terminations", terminations},
                        {"convergence", r.curve}};
    if (with_holdout) j["holdout_rms"] = r.holdout_rms;
    return j;
}

namespace {
MeasuredRenderedError measure_rendered_error(const LevelStore& store, const ModelFile& model) {
    const auto start = std::chrono::steady_clock::now();
    MeasuredRenderedError m{rendered_error(store, model), 0};
    m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return m;
}
}  // namespace

nlohmann::json write_fit_report(const std::filesystem::path& model_file, const ModelFile& model, const FitResult& result,
                                const Dataset& dataset, const LevelStore& store, const std::string& device,
                                const MeasuredRenderedError& measured) {
    const bool holdout = model.fit.value("holdout", 0.0) > 0;
    nlohmann::json levels = nlohmann::json::array();
    for (const LevelReport& r : result.levels) levels.push_back(level_report_json(r, holdout));
    const nlohmann::json rendered = rendered_error_json(measured.levels);
    const double render_seconds = measured.seconds;
    nlohmann::json report = {{"dataset", dataset.summary()},
                             {"software", model.software},
                             {"device", device},
                             {"model", {{"file", model_file.string()},
                                        {"bytes", std::filesystem::file_size(model_file)},
                                        {"shape", model.shape.describe()}}},
                             {"store_bytes", store.total_bytes()},
                             {"seconds", result.seconds},
                             {"levels", levels},
                             {"rendered_error", rendered},
                             {"rendered_error_seconds", render_seconds},
                             {"settings", model.fit}};
    if (result.chosen_angle_warmup >= 0) report["angle_warmup_chosen"] = result.chosen_angle_warmup;
    const std::filesystem::path dir = fit_report_dir(model_file);
    std::vector<ConvergenceSeries> curves;
    for (const LevelReport& r : result.levels) {
        ConvergenceSeries c{cat("level ", r.level, " (", r.width, "x", r.height, ")"), {}, r.curve};
        for (std::size_t k = 0; k < r.curve.size(); ++k) c.x.push_back(double(k + 1));
        if (!c.y.empty()) curves.push_back(std::move(c));
    }
    nlohmann::json images = nlohmann::json::object();
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    require(!ec, dir.string(), ": cannot create the report folder: ", ec.message());
    if (!curves.empty()) {
        write_convergence_svg(dir / "convergence.svg", curves,
                              cat(dataset.name(), ": ", model.shape.describe(), " (sqrt of the mean objective)"));
        images["convergence"] = "convergence.svg";  // in the report's folder, like the comparison images
    }
    images["comparison"] = comparison_json(write_comparison_images(dir, store, model, 0, representative_samples(store, 4)));
    report["images"] = images;
    write_json_durably(fit_report_file(model_file), report);
    return report;
}

WrittenFit write_model_and_report(const std::filesystem::path& model_file, const FitResult& result, Precision model_precision,
                                  const Dataset& dataset, const LevelStore& store, const std::string& device) {
    WrittenFit written{result.model, {}};
    ModelFile& model = written.model;
    model.precision = model_precision;
    model.color = dataset.decode() == Decode::srgb ? "srgb-decoded" : "stored";
    // The rendered error of the model as the viewer will get it (the planes as stored: fp16 rounded),
    // measured once, before the file is written: the viewer's recommended filter, then the report.
    ModelFile as_written = as_stored(model);
    const MeasuredRenderedError rendered = measure_rendered_error(store, as_written);
    const std::string filter(model_filter_name(recommended_filter(rendered.levels)));
    model.fit[kViewerFilterKey] = as_written.fit[kViewerFilterKey] = filter;
    write_model(model_file, model);
    written.report = write_fit_report(model_file, as_written, result, dataset, store, device, rendered);
    return written;
}

}  // namespace btf
