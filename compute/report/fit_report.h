// The image parts of a fit's report: a convergence plot (RMS against L-BFGS round or iteration, SVG)
// and, for a few direction samples, the measured level, the model's prediction and their difference
// side by side (PNG), with the per-sample RMS for the JSON report.
//
// Contract:
// - Everything is written atomically (beside the target, then renamed into place). A call that
//   throws leaves none of the files it was writing behind. Errors are btf::Error and name what is
//   wrong: the file or folder, the series, the level index, the sample index.
// - Comparison images are evaluated on the CPU in double with the model's one definition
//   (planes_to_params, then srbf_predict: srbf_model.h); values are linear RGB as stored (the
//   store's values, no transfer curve), written as 8-bit PNG clamped to [0, 1] (write_image).
// - The image functions need neither Vulkan nor the fitter; write_fit_report puts everything together
//   for a finished fit (what btf-fit and the server write beside a model).
#pragma once

#include <cstddef>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/dataset.h"
#include "data/level_store.h"
#include "fit/fitter.h"
#include "model/directions.h"
#include "model/model_file.h"
#include "report/rendered_error.h"

namespace btf {

// ---- convergence plot ----

// One line of the plot: x the L-BFGS round or iteration, y the RMS at it (x.size() == y.size()).
struct ConvergenceSeries {
    std::string label;
    std::vector<double> x;
    std::vector<double> y;
};

struct ConvergencePlotOptions {
    std::string x_label = "L-BFGS round";
    std::string y_label = "RMS";
};

// Writes a self-contained SVG line plot: a linear x axis and a log-scale y axis with tick labels,
// one <polyline> per series (in order, colours cycling through a fixed palette), a legend with the
// labels and the title. Points whose y is not positive and finite, or whose x is not finite, are
// skipped (a series may lose all its points; its polyline is then empty). Throws btf::Error naming
// the file when there is no series, a series has no points or x and y sizes that differ, no point
// at all can be plotted, or the file cannot be written.
void write_convergence_svg(const std::filesystem::path& file, std::span<const ConvergenceSeries> series,
                           std::string_view title, const ConvergencePlotOptions& options = {});

// ---- comparison images ----

// An absolute error of kDefaultErrorFullScale (per channel, as a share of the data's display range)
// is white in the error image.
inline constexpr double kDefaultErrorFullScale = 0.25;

struct ComparisonOptions {
    // The error image shows |model - measured| / (error_full_scale x display range) per channel,
    // clamped to [0, 1].
    double error_full_scale = kDefaultErrorFullScale;
};

struct SampleComparison {
    std::size_t sample = 0;  // index into the store's samples
    Vec3 light{0.0}, view{0.0};
    std::filesystem::path measured, model, error;  // the PNGs written (what a page shows)
    std::filesystem::path measured_exr, model_exr, error_exr;  // the float copies: values as they are
    // Over every texel and channel of the level, before clamping: sqrt(mean (model - measured)^2)
    // and max |model - measured|.
    double rms = 0;
    double max_abs_error = 0;
};

struct ComparisonReport {
    std::size_t store_level = 0;  // model.first_level + model_level_index
    uint32_t width = 0, height = 0;
    double error_full_scale = kDefaultErrorFullScale;
    // What white is in the PNGs: 1 for data within [0, 1] (the stored values as they are), else the
    // 99.9th percentile of the measured values shown (HDR data, tone-mapped by this one exposure).
    double display_range = 1;
    std::vector<SampleComparison> samples;  // in the order of sample_indices
};

// For every s in sample_indices writes, into dir (created when absent), the level's texel grid
// (model.levels[model_level_index], which is store level model.first_level + model_level_index) as
//   sample_<s>_measured.png  the store's values of sample s, divided by the display range
//   sample_<s>_model.png     the model's prediction for (store.sample_lights()[s], store.sample_views()[s]),
//                            divided by the same
//   sample_<s>_error.png     |model - measured| / (options.error_full_scale x the display range)
//   sample_<s>_{measured,model}.exr  the same values, float, not scaled or clamped
//   sample_<s>_error.exr     model - measured, float, signed, not scaled
// The display range is 1 unless the measured values shown exceed 1 (HDR data): then their 99.9th
// percentile, so that an HDR capture's images are neither clipped white nor its error scaled as if
// its values were in [0, 1].
// Throws btf::Error when the level index is out of the model's levels or names a store level that
// is absent or of another size, the model's planes do not match its shape, a sample index is out of
// range or repeated, the scale is not positive, or dir cannot be created or written (naming it).
ComparisonReport write_comparison_images(const std::filesystem::path& dir, const LevelStore& store,
                                         const ModelFile& model, std::size_t model_level_index,
                                         std::span<const std::size_t> sample_indices,
                                         const ComparisonOptions& options = {});

// The report as JSON for the fit's report file: {"store_level", "width", "height",
// "error_full_scale", "display_range", "samples": [{"sample", "light", "view", "measured", "model",
// "error", "measured_exr", "model_exr", "error_exr", "rms", "max_abs_error"}]}, the files by their
// names (they lie together in the folder written to).
nlohmann::json comparison_json(const ComparisonReport& report);

// Picks min(count, number of samples) distinct, spread-out samples, deterministically from the
// directions alone (any direction set), in this order: near-normal (light and view closest to the
// normal), mirror-like (view closest to the light's mirror image, light preferably near 45 degrees),
// grazing (light and view closest to the horizon, preferably 90 degrees apart in azimuth),
// back-scatter (view closest to the light, preferably near 45 degrees); then, to fill count, each
// next the sample farthest from all chosen ones in (light, view). Ties go to the lower index.
std::vector<std::size_t> representative_samples(std::span<const Vec3> lights, std::span<const Vec3> views,
                                                std::size_t count);
std::vector<std::size_t> representative_samples(const LevelStore& store, std::size_t count);

// ---- the whole report ----

// Where a model's report goes: MODEL.report.json and the folder MODEL.report/.
std::filesystem::path fit_report_file(const std::filesystem::path& model_file);
std::filesystem::path fit_report_dir(const std::filesystem::path& model_file);

// One level of a fit as the report's JSON: size, RMS (and held-out RMS when the fit held samples
// out), time, evaluations, mean iterations, terminations by name, convergence curve.
nlohmann::json level_report_json(const LevelReport& level, bool with_holdout);

// Writes the report of a finished fit whose model (as written, `model`) is at model_file: the
// convergence plot and the comparison images of four representative directions at the model's
// finest level into fit_report_dir, then the JSON (dataset, device, model file and shape, store
// size, time, levels, the rendered error of every level (rendered_error.h), settings, images)
// atomically to fit_report_file. Returns the JSON. `rendered`: the model's rendered error, measured
// by the caller (which also chose the viewer's filter from it), and how long that took.
struct MeasuredRenderedError {
    std::vector<LevelRenderedError> levels;
    double seconds = 0;
};
nlohmann::json write_fit_report(const std::filesystem::path& model_file, const ModelFile& model, const FitResult& result,
                                const Dataset& dataset, const LevelStore& store, const std::string& device,
                                const MeasuredRenderedError& rendered);

// What a finished fit leaves, as btf-fit, the server and btf-shard write it: the model file (in
// `model_precision`, its colour named by how the dataset was decoded, the filter its measured
// rendered error recommends to viewers in its settings: kViewerFilterKey, recommended_filter),
// atomically, then its report (write_fit_report). Returns the model as written and the report.
struct WrittenFit {
    ModelFile model;
    nlohmann::json report;
};
WrittenFit write_model_and_report(const std::filesystem::path& model_file, const FitResult& result, Precision model_precision,
                                 const Dataset& dataset, const LevelStore& store, const std::string& device);

}  // namespace btf
