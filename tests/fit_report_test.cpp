// The report's images: comparison PNGs against the model's CPU evaluation and the store's data, the
// convergence SVG, the choice of representative samples, and bad input rejected with messages that
// name the problem. (The suites are named fit_report_* so that `ctest -R fit_report` selects them:
// ctest matches the gtest names, not the executable's.)
#include "report/fit_report.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "data/pyramid.h"
#include "model/srbf_model.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

const std::vector<Angles> kLights = {{0, 0}, {45, 0}, {75, 90}, {60, 270}};
const std::vector<Angles> kViews = {{0, 0}, {45, 180}, {75, 90}, {30, 45}};
constexpr uint32_t kWidth = 8, kHeight = 6;  // levels 8x6, 4x3, 2x1, 1x1
const ModelShape kShape{3, 2, Reparam::optimal};
constexpr double kPngTolerance = 0.5 / 255 + 1e-6;  // 8-bit rounding

// Known parameters per texel of a level: the shared start with angles and amplitudes varying over
// the texels (so that a mix-up of texels or levels shows).
std::vector<double> texel_params(uint32_t level, uint32_t x, uint32_t y, double amplitude_offset = 0) {
    std::vector<double> p = default_params(kShape);
    for (uint32_t k = 0; k < kShape.modes; ++k) p[k] += 0.4 * x - 0.3 * y + 0.5 * level;
    for (uint32_t j = 0; j < kShape.lobes; ++j)
        for (uint32_t c = 0; c < 3; ++c)
            p[kShape.lobe_offset(j) + c] = 0.1 + 0.05 * c + 0.02 * x + 0.02 * y * j + 0.03 * level + amplitude_offset;
    return p;
}

std::vector<double> level_params(uint32_t level, uint32_t width, uint32_t height, double amplitude_offset = 0) {
    std::vector<double> params;
    for (uint32_t y = 0; y < height; ++y)
        for (uint32_t x = 0; x < width; ++x) {
            const auto p = texel_params(level, x, y, amplitude_offset);
            params.insert(params.end(), p.begin(), p.end());
        }
    return params;
}

// A model of levels first_level .. first_level + count - 1 of the dataset's pyramid.
ModelFile make_model(uint32_t first_level, std::size_t count, double amplitude_offset = 0) {
    ModelFile m;
    m.shape = kShape;
    m.first_level = first_level;
    m.source_name = "fit-report-test";
    const auto sizes = pyramid_level_sizes(kWidth, kHeight);
    for (std::size_t l = first_level; l < first_level + count; ++l) {
        ModelLevel level;
        level.width = sizes[l].width, level.height = sizes[l].height;
        level.planes = params_to_planes(
            kShape, level_params(static_cast<uint32_t>(l), level.width, level.height, amplitude_offset),
            sizes[l].texel_count());
        m.levels.push_back(std::move(level));
    }
    return m;
}

double predict(uint32_t level, uint32_t x, uint32_t y, const Vec3& light, const Vec3& view, uint32_t c,
               double amplitude_offset = 0) {
    return srbf_predict(kShape, texel_params(level, x, y, amplitude_offset).data(), light, view)[c];
}

// A dataset rendered from the model's level 0 (float EXR, fp32 store: level 0 holds it exactly),
// times `scale` (an HDR capture's range when large).
struct RenderedData {
    test::TempDir dir;
    std::optional<LevelStore> store;
    explicit RenderedData(double scale = 1) {
        test::write_bonn_dataset(dir / "data", kLights, kViews, kWidth, kHeight, PixelFormat::float32,
                                 [scale](uint32_t x, uint32_t y, uint32_t c, std::size_t sample) {
                                     const Vec3 light = direction_from_angles(kLights[sample % kLights.size()]);
                                     const Vec3 view = direction_from_angles(kViews[sample / kLights.size()]);
                                     return static_cast<float>(scale * predict(0, x, y, light, view, c));
                                 });
        StoreOptions options;
        options.precision = Precision::fp32;
        options.tile_size = 4;  // partial edge tiles
        store.emplace(LevelStore::build(Dataset::open(dir / "data"), dir / "store", options));
    }
};

RenderedData& data() {
    static RenderedData d;
    return d;
}

float clamp01(double v) { return static_cast<float>(std::clamp(v, 0.0, 1.0)); }

std::vector<float> texel_of(std::size_t level, uint32_t x, uint32_t y) {
    std::vector<float> t(data().store->values_per_texel());
    data().store->read_texel(level, x, y, t);
    return t;
}

TEST(FitReportComparisonImages, ModelOfTheDataMatchesItAndItsErrorImageIsBlack) {
    const LevelStore& store = *data().store;
    ASSERT_EQ(store.sample_count(), 16u);
    test::TempDir out;
    const ModelFile model = make_model(0, 2);
    const std::vector<std::size_t> samples = {5, 0, 13};
    const ComparisonReport report = write_comparison_images(out / "images", store, model, 0, samples);
    EXPECT_EQ(report.store_level, 0u);
    EXPECT_EQ(report.width, kWidth);
    EXPECT_EQ(report.height, kHeight);
    EXPECT_EQ(report.error_full_scale, 0.25);
    ASSERT_EQ(report.samples.size(), samples.size());
    // The measured values here reach a little over 1: white is their 99.9th percentile.
    const double range = report.display_range;
    EXPECT_GE(range, 1.0);
    EXPECT_LT(range, 2.0);
    std::size_t clamped = 0, lit = 0;
    for (std::size_t k = 0; k < samples.size(); ++k) {
        const SampleComparison& c = report.samples[k];
        const std::size_t s = samples[k];
        EXPECT_EQ(c.sample, s);
        EXPECT_EQ(c.light, store.sample_lights()[s]);
        EXPECT_EQ(c.view, store.sample_views()[s]);
        EXPECT_EQ(c.measured, out / "images" / ("sample_" + std::to_string(s) + "_measured.png"));
        EXPECT_EQ(c.model, out / "images" / ("sample_" + std::to_string(s) + "_model.png"));
        EXPECT_EQ(c.error, out / "images" / ("sample_" + std::to_string(s) + "_error.png"));
        EXPECT_LT(c.rms, 1e-5) << "sample " << s;
        EXPECT_LT(c.max_abs_error, 1e-5) << "sample " << s;
        const Image measured = read_image_rgb(c.measured), predicted = read_image_rgb(c.model),
                    error = read_image_rgb(c.error);
        const Image measured_exr = read_image_rgb(c.measured_exr), predicted_exr = read_image_rgb(c.model_exr);
        for (const Image* image : {&measured, &predicted, &error, &measured_exr, &predicted_exr}) {
            ASSERT_EQ(image->width, kWidth);
            ASSERT_EQ(image->height, kHeight);
        }
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = 0; x < kWidth; ++x) {
                const std::vector<float> t = texel_of(0, x, y);
                for (uint32_t ch = 0; ch < 3; ++ch) {
                    const double expected = predict(0, x, y, c.light, c.view, ch);
                    clamped += expected > range || expected < 0;
                    lit += expected > 0.05 * range && expected < 0.95 * range;
                    ASSERT_NEAR(predicted.at(x, y, ch), clamp01(expected / range), kPngTolerance)
                        << "model, sample " << s << " texel " << x << "," << y << " channel " << ch;
                    ASSERT_NEAR(measured.at(x, y, ch), clamp01(t[s * 3 + ch] / range), kPngTolerance)
                        << "measured, sample " << s << " texel " << x << "," << y << " channel " << ch;
                    ASSERT_NEAR(predicted_exr.at(x, y, ch), expected, 1e-6 * (1 + std::abs(expected))) << "model.exr, sample " << s;
                    ASSERT_EQ(measured_exr.at(x, y, ch), t[s * 3 + ch]) << "measured.exr, sample " << s;
                    ASSERT_EQ(error.at(x, y, ch), 0.0f) << "error, sample " << s << " texel " << x << "," << y;
                }
            }
    }
    EXPECT_GT(lit, 3 * clamped) << "the test pattern must mostly lie inside [0, 1] to test the values";

    const nlohmann::json j = comparison_json(report);
    EXPECT_EQ(j["store_level"], 0);
    EXPECT_EQ(j["error_full_scale"], 0.25);
    ASSERT_EQ(j["samples"].size(), 3u);
    EXPECT_EQ(j["samples"][0]["sample"], 5);
    EXPECT_EQ(j["samples"][0]["measured"], "sample_5_measured.png");
    EXPECT_EQ(j["samples"][0]["error"], "sample_5_error.png");
    EXPECT_EQ(j["samples"][0]["error_exr"], "sample_5_error.exr");
    EXPECT_EQ(j["display_range"], report.display_range);
    EXPECT_DOUBLE_EQ(j["samples"][2]["rms"].get<double>(), report.samples[2].rms);
    // Nothing but the nine images and their nine float copies (no partial files).
    std::size_t files = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(out / "images")) ++files;
    EXPECT_EQ(files, 18u);
}

TEST(FitReportComparisonImages, ErrorImageIsTheScaledDifferenceAndRmsIsMeasured) {
    const LevelStore& store = *data().store;
    test::TempDir out;
    constexpr double kOffset = 0.2;  // every amplitude raised: the model is off the data
    const ModelFile model = make_model(0, 1, kOffset);
    ComparisonOptions options;
    options.error_full_scale = 0.1;
    const std::vector<std::size_t> samples = {10, 6};
    const ComparisonReport report = write_comparison_images(out.path(), store, model, 0, samples, options);
    EXPECT_EQ(report.error_full_scale, 0.1);
    ASSERT_EQ(report.samples.size(), 2u);
    for (const SampleComparison& c : report.samples) {
        const Image error = read_image_rgb(c.error), signed_error = read_image_rgb(c.error_exr);
        double squared = 0, max_abs = 0;
        std::size_t grey = 0;
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = 0; x < kWidth; ++x) {
                const std::vector<float> t = texel_of(0, x, y);
                for (uint32_t ch = 0; ch < 3; ++ch) {
                    const double d = predict(0, x, y, c.light, c.view, ch, kOffset) - t[c.sample * 3 + ch];
                    squared += d * d;
                    max_abs = std::max(max_abs, std::abs(d));
                    grey += error.at(x, y, ch) > 0;
                    ASSERT_NEAR(error.at(x, y, ch), clamp01(std::abs(d) / (0.1 * report.display_range)), kPngTolerance)
                        << "sample " << c.sample << " texel " << x << "," << y << " channel " << ch;
                    ASSERT_NEAR(signed_error.at(x, y, ch), d, 1e-6) << "error.exr: model - measured, signed";
                }
            }
        const double rms = std::sqrt(squared / (kWidth * kHeight * 3));
        EXPECT_GT(rms, 0.005) << "the offset model must differ from the data";
        EXPECT_GT(grey, kWidth * kHeight) << "the error image shows the difference";
        EXPECT_NEAR(c.rms, rms, 1e-6 * (1 + rms)) << "sample " << c.sample;
        EXPECT_NEAR(c.max_abs_error, max_abs, 1e-6) << "sample " << c.sample;
    }
}

TEST(FitReportComparisonImages, HdrDataIsShownWithinItsRangeAndKeptWholeInTheFloatCopies) {
    constexpr double kHdrScale = 20;  // values up to ~3.6: an HDR capture, not [0, 1]
    RenderedData hdr(kHdrScale);
    test::TempDir out;
    const ModelFile model = make_model(0, 1);  // the data / 20: off by 19/20 of it
    const std::vector<std::size_t> samples = {5, 10};
    const ComparisonReport report = write_comparison_images(out.path(), *hdr.store, model, 0, samples);
    const double range = report.display_range;
    // White is the 99.9th percentile of the values shown (here the second largest of 288).
    std::vector<float> all;
    for (std::size_t s : samples)
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = 0; x < kWidth; ++x) {
                std::vector<float> t(hdr.store->values_per_texel());
                hdr.store->read_texel(0, x, y, t);
                for (uint32_t ch = 0; ch < 3; ++ch) all.push_back(t[s * 3 + ch]);
            }
    std::sort(all.begin(), all.end());
    EXPECT_EQ(range, all[static_cast<std::size_t>(static_cast<double>(all.size() - 1) * 0.999)]);
    EXPECT_GT(range, 2.0) << "the range must follow the data, not [0, 1]";
    std::size_t values = 0, saturated = 0, shown = 0;
    for (const SampleComparison& c : report.samples) {
        const Image measured = read_image_rgb(c.measured), error = read_image_rgb(c.error);
        const Image measured_exr = read_image_rgb(c.measured_exr), error_exr = read_image_rgb(c.error_exr);
        for (uint32_t y = 0; y < kHeight; ++y)
            for (uint32_t x = 0; x < kWidth; ++x) {
                std::vector<float> t(hdr.store->values_per_texel());
                hdr.store->read_texel(0, x, y, t);
                for (uint32_t ch = 0; ch < 3; ++ch) {
                    const double m = t[c.sample * 3 + ch], d = predict(0, x, y, c.light, c.view, ch) - m;
                    ++values;
                    saturated += measured.at(x, y, ch) >= 1.0f;
                    shown += measured.at(x, y, ch) > 0.02f && measured.at(x, y, ch) < 0.98f;
                    ASSERT_NEAR(measured.at(x, y, ch), clamp01(m / range), kPngTolerance);
                    ASSERT_NEAR(error.at(x, y, ch), clamp01(std::abs(d) / (0.25 * range)), kPngTolerance);
                    ASSERT_EQ(measured_exr.at(x, y, ch), static_cast<float>(m)) << "the float copy is the value itself";
                    ASSERT_NEAR(error_exr.at(x, y, ch), d, 1e-5 * (1 + std::abs(d)));
                }
            }
    }
    EXPECT_LE(saturated, values / 100) << "an HDR capture's images are not clipped white";
    EXPECT_GT(shown, values / 2) << "most values lie inside the shown range";
    EXPECT_EQ(comparison_json(report).at("display_range"), range);
}

TEST(FitReportComparisonImages, ACoarserModelLevelIsComparedWithItsStoreLevel) {
    const LevelStore& store = *data().store;
    test::TempDir out;
    const std::vector<std::size_t> samples = {7};
    // Level 1 of a model from level 0, and level 0 of a model from level 1: both store level 1.
    const ModelFile from0 = make_model(0, 2), from1 = make_model(1, 2);
    const ComparisonReport a = write_comparison_images(out / "a", store, from0, 1, samples);
    const ComparisonReport b = write_comparison_images(out / "b", store, from1, 0, samples);
    for (const ComparisonReport* r : {&a, &b}) {
        EXPECT_EQ(r->store_level, 1u);
        EXPECT_EQ(r->width, 4u);
        EXPECT_EQ(r->height, 3u);
        ASSERT_EQ(r->samples.size(), 1u);
        const SampleComparison& c = r->samples[0];
        const Image measured = read_image_rgb(c.measured), predicted = read_image_rgb(c.model);
        ASSERT_EQ(measured.width, 4u);
        ASSERT_EQ(predicted.height, 3u);
        for (uint32_t y = 0; y < 3; ++y)
            for (uint32_t x = 0; x < 4; ++x) {
                const std::vector<float> t = texel_of(1, x, y);
                for (uint32_t ch = 0; ch < 3; ++ch) {
                    ASSERT_NEAR(measured.at(x, y, ch), clamp01(t[7 * 3 + ch] / r->display_range), kPngTolerance) << x << "," << y;
                    ASSERT_NEAR(predicted.at(x, y, ch), clamp01(predict(1, x, y, c.light, c.view, ch) / r->display_range),
                                kPngTolerance)
                        << x << "," << y;
                }
            }
        EXPECT_GT(c.rms, 0.0);  // level 1 of the model is not the pyramid of level 0's data
    }
    EXPECT_EQ(a.samples[0].rms, b.samples[0].rms);
}

TEST(FitReportComparisonImages, BadInputIsRejectedNamingTheProblem) {
    const LevelStore& store = *data().store;
    test::TempDir out;
    const fs::path dir = out / "images";
    const ModelFile model = make_model(0, 2);
    const std::vector<std::size_t> ok = {1};
    auto error = [&](const ModelFile& m, std::size_t level, std::vector<std::size_t> samples,
                     const fs::path& where = {}) {
        return test::error_of([&] { write_comparison_images(where.empty() ? dir : where, store, m, level, samples); });
    };
    EXPECT_THAT(error(model, 2, ok), HasSubstr("model level index 2 is out of range (the model has 2 levels)"));
    EXPECT_THAT(error(model, 0, {16}), HasSubstr("sample index 16 is out of range (the store has 16 samples)"));
    EXPECT_THAT(error(model, 0, {3, 1, 3}), HasSubstr("sample index 3 is listed twice"));
    ModelFile shifted = model;
    shifted.first_level = 1;
    EXPECT_THAT(error(shifted, 0, ok), HasSubstr("model level 0 is 8x6 but store level 1 is 4x3"));
    shifted.first_level = 3;
    EXPECT_THAT(error(shifted, 1, ok), HasSubstr("model level 1 is dataset level 4"));
    EXPECT_THAT(error(shifted, 1, ok), HasSubstr("has levels 0 to 3"));
    ModelFile truncated = model;
    truncated.levels[0].planes.pop_back();
    EXPECT_THAT(error(truncated, 0, ok), HasSubstr("model level 0 holds"));
    ComparisonOptions zero;
    zero.error_full_scale = 0;
    EXPECT_THAT(test::error_of([&] { write_comparison_images(dir, store, model, 0, ok, zero); }),
                HasSubstr("error_full_scale must be positive"));
    EXPECT_FALSE(fs::exists(dir)) << "rejected input writes nothing";

    test::write_file(out / "a-file", "x");
    EXPECT_THAT(error(model, 0, ok, out / "a-file"), HasSubstr((out / "a-file").string() + ": exists and is not a folder"));
    EXPECT_THAT(error(model, 0, ok, out / "a-file" / "sub"),
                HasSubstr((out / "a-file" / "sub").string() + ": cannot create the folder"));
}

// ---- convergence plot ----

std::string read_text(const fs::path& f) {
    std::ifstream in(f, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t occurrences(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t i = text.find(what); i != std::string::npos; i = text.find(what, i + 1)) ++n;
    return n;
}

// Whether the text is well-formed XML as far as its tags go: every tag closed, properly nested, one
// root, and no '<' or '&' where escaping was needed.
::testing::AssertionResult well_formed(const std::string& text) {
    std::vector<std::string> open;
    std::size_t roots = 0, i = 0;
    while ((i = text.find('<', i)) != std::string::npos) {
        if (text.compare(i, 4, "<!--") == 0) {
            const std::size_t end = text.find("-->", i);
            if (end == std::string::npos) return ::testing::AssertionFailure() << "unterminated comment at " << i;
            i = end + 3;
            continue;
        }
        const std::size_t end = text.find('>', i);
        if (end == std::string::npos) return ::testing::AssertionFailure() << "unterminated tag at " << i;
        const std::string tag = text.substr(i + 1, end - i - 1);
        if (tag.find('<') != std::string::npos) return ::testing::AssertionFailure() << "'<' inside tag " << tag;
        i = end + 1;
        if (tag.starts_with("?")) continue;
        if (tag.starts_with("/")) {
            if (open.empty() || open.back() != tag.substr(1))
                return ::testing::AssertionFailure() << "</" << tag.substr(1) << "> closes "
                                                     << (open.empty() ? "nothing" : "<" + open.back() + ">");
            open.pop_back();
            continue;
        }
        if (open.empty()) ++roots;
        if (!tag.ends_with("/")) open.push_back(tag.substr(0, tag.find_first_of(" \t\n")));
    }
    if (!open.empty()) return ::testing::AssertionFailure() << "<" << open.back() << "> is not closed";
    if (roots != 1) return ::testing::AssertionFailure() << roots << " root elements";
    for (std::size_t a = text.find('&'); a != std::string::npos; a = text.find('&', a + 1)) {
        const std::string rest = text.substr(a, 6);
        if (!rest.starts_with("&amp;") && !rest.starts_with("&lt;") && !rest.starts_with("&gt;") &&
            !rest.starts_with("&quot;") && !rest.starts_with("&apos;"))
            return ::testing::AssertionFailure() << "bare '&' at " << a;
    }
    return ::testing::AssertionSuccess();
}

// The (x, y) pairs of every polyline's points attribute, in order.
std::vector<std::vector<std::pair<double, double>>> polylines(const std::string& text) {
    std::vector<std::vector<std::pair<double, double>>> out;
    for (std::size_t i = text.find("<polyline"); i != std::string::npos; i = text.find("<polyline", i + 1)) {
        const std::size_t a = text.find("points=\"", i) + 8, b = text.find('"', a);
        std::istringstream in(text.substr(a, b - a));
        std::vector<std::pair<double, double>> points;
        double x = 0, y = 0;
        char comma = 0;
        while (in >> x >> comma >> y) points.emplace_back(x, y);
        out.push_back(points);
    }
    return out;
}

TEST(FitReportConvergenceSvg, OnePolylinePerSeriesOnALogAxisWithLegendAndTitle) {
    test::TempDir out;
    const fs::path file = out / "convergence.svg";
    const std::vector<ConvergenceSeries> series = {
        {"level 3 <K=3> & co", {0, 1, 2, 3}, {0.1, 0.05, 0.02, 0.011}},
        {"level 2", {0, 1, 2, 3, 4}, {0.2, 0.0, -1.0, std::nan(""), 0.03}},  // three points skipped
        {"level 1", {5}, {0.004}},
    };
    write_convergence_svg(file, series, "Fit of \"corduroy\"");
    const std::string svg = read_text(file);
    EXPECT_TRUE(svg.starts_with("<?xml"));
    EXPECT_THAT(svg, HasSubstr("<svg xmlns=\"http://www.w3.org/2000/svg\""));
    EXPECT_TRUE(svg.ends_with("</svg>\n"));
    EXPECT_TRUE(well_formed(svg));
    EXPECT_EQ(occurrences(svg, "<polyline"), 3u);
    EXPECT_THAT(svg, HasSubstr(">level 3 &lt;K=3&gt; &amp; co</text>"));
    EXPECT_THAT(svg, HasSubstr(">level 2</text>"));
    EXPECT_THAT(svg, HasSubstr(">level 1</text>"));
    EXPECT_THAT(svg, HasSubstr(">Fit of &quot;corduroy&quot;</text>"));
    EXPECT_THAT(svg, HasSubstr(">L-BFGS round</text>"));
    // y from 0.002 to 0.2 (1, 2, 5 times powers of ten around 0.004 .. 0.2), x from 0 to 5.
    for (const char* tick : {">0.002</text>", ">0.005</text>", ">0.01</text>", ">0.1</text>", ">0.2</text>",
                             ">0</text>", ">5</text>"})
        EXPECT_THAT(svg, HasSubstr(tick));
    EXPECT_THAT(svg, Not(HasSubstr(">0.001</text>")));
    EXPECT_THAT(svg, Not(HasSubstr(">0.5</text>")));

    const auto lines = polylines(svg);
    ASSERT_EQ(lines.size(), 3u);
    ASSERT_EQ(lines[0].size(), 4u);
    ASSERT_EQ(lines[1].size(), 2u);
    ASSERT_EQ(lines[2].size(), 1u);
    // x linear: equal steps; y logarithmic: pixel distances proportional to log ratios, up is larger.
    const auto& a = lines[0];
    EXPECT_NEAR(a[1].first - a[0].first, a[3].first - a[2].first, 0.02);
    EXPECT_LT(a[0].second, a[1].second);
    EXPECT_NEAR((a[1].second - a[0].second) / (a[3].second - a[0].second), std::log(0.5) / std::log(0.11), 1e-3);
    EXPECT_LT(lines[1][0].second, a[0].second);  // 0.2 above 0.1
    EXPECT_GT(lines[2][0].first, lines[1][1].first);  // x = 5 right of x = 4

    std::size_t files = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(out.path())) ++files;
    EXPECT_EQ(files, 1u) << "no partial file left behind";
}

TEST(FitReportConvergenceSvg, BadInputThrowsNamingTheFileAndTheProblem) {
    test::TempDir out;
    const fs::path file = out / "plot.svg";
    auto error = [&](std::vector<ConvergenceSeries> series, const fs::path& f) {
        return test::error_of([&] { write_convergence_svg(f, series, "t"); });
    };
    EXPECT_THAT(error({}, file), HasSubstr(file.string() + ": no series to plot"));
    EXPECT_THAT(error({{"a", {1, 2}, {0.1, 0.2}}, {"b", {1, 2, 3}, {0.1, 0.2}}}, file),
                HasSubstr(file.string() + ": series 1 (\"b\") has 3 x values but 2 y values"));
    EXPECT_THAT(error({{"a", {1}, {0.1}}, {"empty", {}, {}}}, file),
                HasSubstr(file.string() + ": series 1 (\"empty\") has no points"));
    EXPECT_THAT(error({{"a", {1, 2}, {0.0, -0.1}}}, file), HasSubstr(file.string() + ": no point to plot"));
    EXPECT_FALSE(fs::exists(file));
    const fs::path unwritable = out / "missing-folder" / "plot.svg";
    EXPECT_THAT(error({{"a", {1}, {0.1}}}, unwritable), HasSubstr(unwritable.string() + ": cannot create"));
}

// ---- representative samples ----

TEST(FitReportRepresentativeSamples, BonnGridGetsNormalMirrorGrazingAndBackScatter) {
    const DirectionSet bonn = DirectionSet::bonn81();
    std::vector<Vec3> lights, views;  // Bonn order: sample = view x 81 + light
    for (std::size_t v = 0; v < 81; ++v)
        for (std::size_t l = 0; l < 81; ++l) lights.push_back(bonn[l]), views.push_back(bonn[v]);
    const std::vector<std::size_t> four = representative_samples(lights, views, 4);
    ASSERT_EQ(four.size(), 4u);
    const double cos45 = std::sqrt(0.5), cos75 = std::cos(75 * std::numbers::pi / 180);
    auto light = [&](std::size_t k) { return lights[four[k]]; };
    auto view = [&](std::size_t k) { return views[four[k]]; };
    EXPECT_EQ(four[0], 0u) << "near-normal: light and view at the normal";
    EXPECT_NEAR(light(1).z, cos45, 1e-9) << "mirror-like";
    EXPECT_NEAR(glm::length(view(1) - Vec3(-light(1).x, -light(1).y, light(1).z)), 0, 1e-9) << "mirror-like";
    EXPECT_NEAR(light(2).z, cos75, 1e-9) << "grazing";
    EXPECT_NEAR(view(2).z, cos75, 1e-9) << "grazing";
    EXPECT_NEAR(light(2).x * view(2).x + light(2).y * view(2).y, 0, 1e-9) << "grazing, azimuths 90 degrees apart";
    EXPECT_NEAR(light(3).z, cos45, 1e-9) << "back-scatter";
    EXPECT_NEAR(glm::length(view(3) - light(3)), 0, 1e-9) << "back-scatter";

    const std::vector<std::size_t> ten = representative_samples(lights, views, 10);
    ASSERT_EQ(ten.size(), 10u);
    EXPECT_TRUE(std::equal(four.begin(), four.end(), ten.begin())) << "more samples extend the fewer";
    EXPECT_EQ(std::set<std::size_t>(ten.begin(), ten.end()).size(), 10u);
    EXPECT_EQ(ten, representative_samples(lights, views, 10)) << "deterministic";
    EXPECT_TRUE(representative_samples(lights, views, 0).empty());
}

TEST(FitReportRepresentativeSamples, AnyDirectionSetAndAtMostEverySample) {
    const LevelStore& store = *data().store;
    const std::vector<std::size_t> three = representative_samples(store, 3);
    ASSERT_EQ(three.size(), 3u);
    auto is = [&](std::size_t k, Angles light, Angles view) {
        return glm::length(store.sample_lights()[three[k]] - direction_from_angles(light)) < 1e-9 &&
               glm::length(store.sample_views()[three[k]] - direction_from_angles(view)) < 1e-9;
    };
    EXPECT_TRUE(is(0, {0, 0}, {0, 0})) << "near-normal, sample " << three[0];
    EXPECT_TRUE(is(1, {45, 0}, {45, 180})) << "mirror-like, sample " << three[1];
    EXPECT_TRUE(is(2, {75, 90}, {75, 90})) << "grazing, sample " << three[2];
    const std::vector<std::size_t> all = representative_samples(store, 100);
    ASSERT_EQ(all.size(), 16u);
    EXPECT_EQ(std::set<std::size_t>(all.begin(), all.end()).size(), 16u);
    EXPECT_THAT(test::error_of([] {
                    const std::vector<Vec3> l(3, Vec3(0, 0, 1)), v(2, Vec3(0, 0, 1));
                    representative_samples(l, v, 1);
                }),
                HasSubstr("3 lights but 2 views"));
}

}  // namespace
}  // namespace btf
