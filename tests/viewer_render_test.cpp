// The viewer's renderer against the fitting library: texel-space renders of a fitted model equal the
// reconstruction kernel (srbf_reconstruct.comp) and the CPU twin (srbf_predict) to float tolerance,
// and match the measured images as well as the fit did; pruned lobes and light below the surface;
// bad model files give clear errors through btf-client render.
#include <cmath>
#include <cstring>
#include <algorithm>
#include <fstream>
#include <random>
#include <tuple>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <xxhash.h>

#include "base/error.h"
#include "fit/fitter.h"
#include "model/model_file.h"
#include "model/model_filter.h"
#include "mesh.h"
#include "offscreen.h"
#include "renderer.h"
#include "texture_map/texture_map.h"
#include "kernels/srbf_kernels.h"
#include "test_support.h"

namespace btf {
namespace {
using ::testing::HasSubstr;
using viewer::ModelTextures;
using viewer::OffscreenRenderer;
using viewer::TargetPrecision;
using viewer::TexelSpaceSettings;
using viewer::SceneSettings;

vk::ContextOptions graphics_context() {
    vk::ContextOptions o;
    o.validation = true;
    o.graphics = true;
    return o;
}

// `bytes` (an 8-bit target) holds the sRGB encoding of `values` (a float target's render of the same).
void expect_srgb_encoded(const viewer::RenderedImage& values, const viewer::RenderedImage& bytes) {
    ASSERT_EQ(values.rgba.size(), bytes.rgba.size());
    for (std::size_t i = 0; i < values.rgba.size(); ++i) {
        if (i % 4 == 3) continue;
        const double v = std::clamp(double(values.rgba[i]), 0.0, 1.0);
        const double encoded = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
        ASSERT_NEAR(bytes.rgba[i], encoded, 0.6 / 255) << i;
    }
}

// A synthetic corduroy of 16x16 texels under 81 lights x 21 views, fitted with J = 6, K = 3: once
// for the suite.
class ViewerRender : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        data_ = new test::SyntheticFit("corduroy", 16, 4);
        FitOptions o;
        o.shape = {6, 3, Reparam::optimal};
        o.iterations = 20;
        o.subsample_iterations = 20;
        o.prune_rms = 0;
        fit_ = new FitResult(fit_store(data_->ctx, *data_->store, o));
        ctx_ = new vk::Context(graphics_context());
    }
    static void TearDownTestSuite() {
        delete ctx_;
        delete fit_;
        delete data_;
    }
    void TearDown() override {
        EXPECT_EQ(ctx_->validation_error_count(), 0u) << ::testing::PrintToString(ctx_->validation_messages());
        ctx_->clear_validation_messages();
    }
    static const ModelFile& model() { return fit_->model; }
    static const LevelStore& store() { return *data_->store; }

    static test::SyntheticFit* data_;
    static FitResult* fit_;
    static vk::Context* ctx_;
};
test::SyntheticFit* ViewerRender::data_ = nullptr;
FitResult* ViewerRender::fit_ = nullptr;
vk::Context* ViewerRender::ctx_ = nullptr;

TEST_F(ViewerRender, TexelSpaceEqualsTheReconstructionKernelAndTheCpuTwin) {
    const ModelTextures textures(*ctx_, model());
    OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::float32);
    SrbfReconstructKernel kernel(data_->ctx, model().shape);
    const auto lights = store().sample_lights(), views = store().sample_views();
    std::size_t compared = 0;
    for (uint32_t level = 0; level < model().levels.size(); ++level) {
        const ModelLevel& l = model().levels[level];
        const std::size_t texels = std::size_t{l.width} * l.height;
        const std::vector<double> params = planes_to_params(model().shape, l.planes, texels);
        const std::vector<float> params_f(params.begin(), params.end());
        for (std::size_t s : {std::size_t{0}, std::size_t{97}, std::size_t{640}, std::size_t{1111}, lights.size() - 1}) {
            const TexelSpaceSettings settings{lights[s], views[s], level, 1.0};
            const auto image = renderer.render_texel_space(settings);
            ASSERT_EQ(image.width, l.width);
            ASSERT_EQ(image.height, l.height);
            const auto kernel_values = kernel.run(params_f, texels, std::span(&lights[s], 1), std::span(&views[s], 1), true);
            for (uint32_t y = 0; y < l.height; ++y)
                for (uint32_t x = 0; x < l.width; ++x) {
                    const std::size_t t = std::size_t{y} * l.width + x;
                    const glm::dvec3 twin = viewer::predict_texel(model(), level, x, y, lights[s], views[s]);
                    for (std::size_t c = 0; c < 3; ++c) {
                        const double rendered = image.rgba[t * 4 + c], reconstructed = kernel_values[t * 3 + c];
                        EXPECT_NEAR(rendered, reconstructed, 2e-5 + 1e-4 * std::abs(reconstructed))
                            << "level " << level << " sample " << s << " texel " << x << "," << y << " channel " << c;
                        EXPECT_NEAR(rendered, twin[int(c)], 2e-5 + 1e-4 * std::abs(twin[int(c)]));
                    }
                    ++compared;
                }
        }
    }
    EXPECT_GT(compared, 5u * 300u);
}

TEST_F(ViewerRender, TexelSpaceMatchesTheMeasuredImagesAsWellAsTheFit) {
    const ModelTextures textures(*ctx_, model());
    OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::float32);
    SrbfReconstructKernel kernel(data_->ctx, model().shape);
    const auto lights = store().sample_lights(), views = store().sample_views();
    const std::size_t S = store().sample_count();
    for (uint32_t level = 0; level < model().levels.size(); ++level) {
        const ModelLevel& l = model().levels[level];
        const std::size_t texels = std::size_t{l.width} * l.height;
        // The measured values of every texel (all samples) at this level.
        std::vector<float> measured(texels * store().values_per_texel());
        for (uint32_t y = 0; y < l.height; ++y)
            for (uint32_t x = 0; x < l.width; ++x)
                store().read_texel(model().first_level + level, x, y,
                                   std::span(measured).subspan((std::size_t{y} * l.width + x) * store().values_per_texel(),
                                                               store().values_per_texel()));
        const auto measured_at = [&](std::size_t t, std::size_t s, std::size_t c) { return double(measured[(t * S + s) * 3 + c]); };
        // Every training direction: the render's RMS over all of them is the fit's RMS at this level.
        double sse = 0;
        for (std::size_t s = 0; s < S; ++s) {
            const auto image = renderer.render_texel_space({lights[s], views[s], level, 1.0});
            for (std::size_t t = 0; t < texels; ++t)
                for (std::size_t c = 0; c < 3; ++c) sse += std::pow(image.rgba[t * 4 + c] - measured_at(t, s, c), 2);
        }
        const double rms = std::sqrt(sse / double(S * texels * 3));
        std::cout << "level " << level << ": render RMS " << rms << ", fit RMS " << l.rms << "\n";
        EXPECT_NEAR(rms / l.rms, 1.0, 0.1) << "level " << level;

        // One training direction: the render's RMS against its measured image is the fitting
        // library's (the reconstruction kernel's) at that direction.
        const std::size_t s = S / 3;
        const std::vector<double> params = planes_to_params(model().shape, l.planes, texels);
        const std::vector<float> params_f(params.begin(), params.end());
        const auto reconstructed = kernel.run(params_f, texels, std::span(&lights[s], 1), std::span(&views[s], 1), false);
        const auto image = renderer.render_texel_space({lights[s], views[s], level, 1.0});
        double render_sse = 0, fit_sse = 0;
        for (std::size_t t = 0; t < texels; ++t)
            for (std::size_t c = 0; c < 3; ++c) {
                render_sse += std::pow(image.rgba[t * 4 + c] - measured_at(t, s, c), 2);
                fit_sse += std::pow(reconstructed[t * 3 + c] - measured_at(t, s, c), 2);
            }
        EXPECT_NEAR(std::sqrt(render_sse / fit_sse), 1.0, 0.1) << "level " << level << " sample " << s;
    }
}

// Between texels and between levels: a magnified, shifted texel-space render with each filtering
// path equals the CPU twin (model_filter.h) pixel for pixel, also across the wrap-around, and the
// two paths differ where the fit's neighbours do.
TEST_F(ViewerRender, SubTexelRendersEqualTheFilteringTwin) {
    const ModelTextures textures(*ctx_, model());
    const Vec3 wi = direction_from_angles({30, 60}), wo = direction_from_angles({45, 200});
    double path_difference = 0;
    std::vector<float> first_path;
    for (ModelFilter filter : kModelFilters) {
        OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::float32, filter);
        for (const auto& [level, between, ox, oy] : {std::tuple{0u, 0.0, 0.5, 0.25}, std::tuple{1u, 0.5, 0.25, 0.5}}) {
            TexelSpaceSettings settings{wi, wo, level, 1.0};
            settings.offset_x = ox, settings.offset_y = oy, settings.magnification = 2, settings.between_levels = between;
            const auto image = renderer.render_texel_space(settings);
            const ModelLevel& l = model().levels[level];
            ASSERT_EQ(image.width, 2 * l.width);
            ASSERT_EQ(image.height, 2 * l.height);
            double worst = 0;
            for (uint32_t py = 0; py < image.height; ++py)
                for (uint32_t px = 0; px < image.width; ++px) {
                    const double u = ((px + 0.5) / 2 + ox) / l.width, v = ((py + 0.5) / 2 + oy) / l.height;
                    const Vec3 twin = filtered_model_value(model(), filter, u, v, level + between, wi, wo);
                    for (int c = 0; c < 3; ++c) {
                        const double rendered = image.rgba[(std::size_t{py} * image.width + px) * 4 + std::size_t(c)];
                        // The parameters path goes through the sampler's own filtering arithmetic.
                        const double tolerance = filter == ModelFilter::texels ? 2e-5 + 1e-4 * std::abs(twin[c])
                                                                               : 2e-4 + 2e-3 * std::abs(twin[c]);
                        EXPECT_NEAR(rendered, twin[c], tolerance) << model_filter_name(filter) << " level " << level << " + "
                                                                  << between << " pixel " << px << "," << py << " channel " << c;
                        worst = std::max(worst, std::abs(rendered - twin[c]));
                    }
                }
            std::printf("%s, level %u + %.1f, offset %.2f,%.2f: largest difference from the twin %.2g\n",
                        std::string(model_filter_name(filter)).c_str(), level, between, ox, oy, worst);
            if (level == 0) {
                if (first_path.empty()) {
                    first_path = image.rgba;
                } else {
                    for (std::size_t i = 0; i < image.rgba.size(); ++i) path_difference = std::max(path_difference, double(std::abs(image.rgba[i] - first_path[i])));
                }
            }
        }
    }
    EXPECT_GT(path_difference, 1e-3) << "the two filtering paths should differ between the fit's texels";
}

// Progressive sampling: a single frame shows at each pixel the one texel the CPU twin chooses
// (stochastic_tap with progressive_tap_numbers), and the frames of an accumulation average to the
// texels path; the resolve pass encodes a linear model on 8-bit targets as a single frame is encoded.
TEST_F(ViewerRender, ProgressiveFramesShowOneTapEachAndAverageToTheTexelsPath) {
    const ModelTextures textures(*ctx_, model());
    const Vec3 wi = direction_from_angles({30, 60}), wo = direction_from_angles({45, 200});
    TexelSpaceSettings settings{wi, wo, 0, 1.0};
    settings.offset_x = 0.5, settings.offset_y = 0.25, settings.magnification = 2, settings.between_levels = 0.5;
    const double lod = 0.5;
    OffscreenRenderer exact(*ctx_, textures, TargetPrecision::float32, ModelFilter::texels),
        one_frame(*ctx_, textures, TargetPrecision::float32, ModelFilter::texels, viewer::TexelSampling::progressive, 1),
        converged(*ctx_, textures, TargetPrecision::float32, ModelFilter::texels, viewer::TexelSampling::progressive, 64);
    ASSERT_TRUE(one_frame.renderer().progressive());
    const auto reference = exact.render_texel_space(settings), single = one_frame.render_texel_space(settings),
               averaged = converged.render_texel_space(settings);
    const ModelLevel& l = model().levels[0];
    std::size_t pixels = 0, chosen_as_twin = 0, one_of_the_taps = 0;
    double single_sse = 0, averaged_sse = 0, averaged_worst = 0, scale = 0;
    for (uint32_t py = 0; py < single.height; ++py)
        for (uint32_t px = 0; px < single.width; ++px) {
            const double u = ((px + 0.5) / 2 + settings.offset_x) / l.width, v = ((py + 0.5) / 2 + settings.offset_y) / l.height;
            const std::size_t at = (std::size_t{py} * single.width + px) * 4;
            auto matches = [&](const SamplerTap& t) {
                const glm::dvec3 value = viewer::predict_texel(model(), t.level, t.x, t.y, wi, wo);
                for (int c = 0; c < 3; ++c)
                    if (std::abs(single.rgba[at + std::size_t(c)] - value[c]) > 2e-5 + 1e-4 * std::abs(value[c])) return false;
                return true;
            };
            ++pixels;
            chosen_as_twin += matches(stochastic_tap(model(), u, v, lod, progressive_tap_numbers(px, py, 0)));
            const std::vector<SamplerTap> taps = sampler_taps(model(), u, v, lod);
            one_of_the_taps += std::any_of(taps.begin(), taps.end(), matches);
            for (int c = 0; c < 3; ++c) {
                const double r = reference.rgba[at + std::size_t(c)];
                single_sse += std::pow(single.rgba[at + std::size_t(c)] - r, 2);
                averaged_sse += std::pow(averaged.rgba[at + std::size_t(c)] - r, 2);
                averaged_worst = std::max(averaged_worst, double(std::abs(averaged.rgba[at + std::size_t(c)] - r)));
                scale = std::max(scale, std::abs(r));
            }
        }
    const double single_rms = std::sqrt(single_sse / double(3 * pixels)), averaged_rms = std::sqrt(averaged_sse / double(3 * pixels));
    std::printf("progressive: %zu of %zu pixels the twin's tap, %zu one of their taps; against the texels path: one frame RMS "
                "%.4g, 64 frames RMS %.4g (largest %.3g, values up to %.3g)\n",
                chosen_as_twin, pixels, one_of_the_taps, single_rms, averaged_rms, averaged_worst, scale);
    // The shader's weights are float, the twin's double: a number within rounding of a weight may pick the other tap.
    EXPECT_GE(double(chosen_as_twin), 0.99 * double(pixels));
    EXPECT_EQ(one_of_the_taps, pixels) << "every pixel of a frame shows one of the texels the sampler reads";
    EXPECT_GT(single_rms, 1e-3) << "a single frame should differ from the texels path between the fit's texels";
    EXPECT_LT(averaged_rms, 0.1 * single_rms) << "64 frames should average to the texels path";

    // A linear model on an 8-bit target: the average encoded once, by the resolve pass.
    ModelFile linear = model();
    linear.color = "srgb-decoded";
    const ModelTextures linear_textures(*ctx_, linear);
    OffscreenRenderer values(*ctx_, linear_textures, TargetPrecision::float32, ModelFilter::texels, viewer::TexelSampling::progressive, 4),
        bytes(*ctx_, linear_textures, TargetPrecision::unorm8, ModelFilter::texels, viewer::TexelSampling::progressive, 4);
    expect_srgb_encoded(values.render_texel_space(settings), bytes.render_texel_space(settings));
    // The light's sphere, a display colour, shows the same through the resolve's encoding as without it.
    OffscreenRenderer exact_bytes(*ctx_, linear_textures, TargetPrecision::unorm8);
    const viewer::GpuMesh plane(*ctx_, viewer::make_plane());
    SceneSettings scene;
    scene.light = {20, 270, 1.5};  // in view, above the plane
    const auto expected = exact_bytes.render_scene(plane, scene, 240, 180), shown = bytes.render_scene(plane, scene, 240, 180);
    std::size_t light_pixels = 0;
    for (std::size_t i = 0; i < expected.rgba.size(); i += 4) {
        if (expected.rgba[i] != 1.0f || std::abs(expected.rgba[i + 1] - 235 / 255.0f) > 1e-6f ||
            std::abs(expected.rgba[i + 2] - 153 / 255.0f) > 1e-6f)
            continue;  // not the sphere's (1, 0.92, 0.6)
        ++light_pixels;
        for (std::size_t c = 0; c < 3; ++c) ASSERT_NEAR(shown.rgba[i + c], expected.rgba[i + c], 1.01 / 255) << "pixel " << i / 4;
    }
    EXPECT_GT(light_pixels, 10u) << "the light's sphere should be in view";
}

TEST_F(ViewerRender, DeadLobesAreLeftOutAndChangeNothing) {
    // Lobe 2's amplitude 0 everywhere: the textures hold J - 1 lobes, and the image is that of the
    // model without it.
    ModelFile zeroed = model();
    const uint32_t K = zeroed.shape.modes;
    for (ModelLevel& l : zeroed.levels) {
        const std::size_t texels = std::size_t{l.width} * l.height;
        float* f = l.planes.data() + (1 + 2 * (1 + K)) * texels * 4;
        std::fill(f, f + texels * 4, 0.0f);
    }
    const ModelTextures textures(*ctx_, zeroed);
    EXPECT_EQ(textures.layout().shape.lobes, zeroed.shape.lobes - 1);
    EXPECT_EQ(textures.layout().live_lobes, (std::vector<uint32_t>{0, 1, 3, 4, 5}));
    EXPECT_EQ(textures.layout().planes.size(), 1 + 5 * (1 + K));

    ModelFile without = zeroed;
    without.shape.lobes -= 1;
    const std::vector<uint32_t> kept{0, 1, 3, 4, 5};
    for (std::size_t level = 0; level < without.levels.size(); ++level) {
        ModelLevel& l = without.levels[level];
        const std::size_t texels = std::size_t{l.width} * l.height;
        l.planes = params_to_planes(without.shape,
                                    select_lobes(zeroed.shape, planes_to_params(zeroed.shape, zeroed.levels[level].planes, texels),
                                                 texels, kept),
                                    texels);
    }
    const ModelTextures reference_textures(*ctx_, without);
    OffscreenRenderer a(*ctx_, textures, TargetPrecision::float32), b(*ctx_, reference_textures, TargetPrecision::float32);
    const TexelSpaceSettings settings{direction_from_angles({30, 60}), direction_from_angles({45, 200}), 0, 1.0};
    const auto x = a.render_texel_space(settings), y = b.render_texel_space(settings);
    ASSERT_EQ(x.rgba.size(), y.rgba.size());
    for (std::size_t i = 0; i < x.rgba.size(); ++i) EXPECT_NEAR(x.rgba[i], y.rgba[i], 1e-6 + 1e-5 * std::abs(y.rgba[i]));
}

TEST_F(ViewerRender, LightBelowTheSurfaceGivesBlack) {
    const ModelTextures textures(*ctx_, model());
    OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::float32);
    const viewer::GpuMesh plane(*ctx_, viewer::make_plane());
    viewer::SceneSettings scene;
    scene.show_light = false;
    const auto lit = renderer.render_scene(plane, scene, 64, 64);
    double lit_sum = 0;
    for (float v : lit.rgba) lit_sum += v;
    EXPECT_GT(lit_sum, 64 * 64 * 0.1);  // alpha alone is 64 * 64
    scene.light.theta_deg = 120;
    const auto dark = renderer.render_scene(plane, scene, 64, 64);
    for (std::size_t i = 0; i < dark.rgba.size(); i += 4)
        for (std::size_t c = 0; c < 3; ++c) ASSERT_EQ(dark.rgba[i + c], 0.0f) << "pixel " << i / 4;
}

// ---- bad model files through the command ----

std::string client() { return "'" + std::string(BTF_CLIENT_BINARY) + "'"; }

// The file with its checksum made right again (so that the reader's other checks are what fails).
void rewrite_checksum(std::string& bytes) {
    const uint64_t c = XXH3_64bits(bytes.data(), bytes.size() - 8);
    std::memcpy(bytes.data() + bytes.size() - 8, &c, 8);
}

std::string read_bytes(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), {}};
}

TEST_F(ViewerRender, BadModelFilesGiveClearErrors) {
    test::TempDir dir;
    const auto good = dir / "good.btfm";
    write_model(good, model());
    const std::string bytes = read_bytes(good);
    const auto render = [&](const std::filesystem::path& file) {
        return test::run_command(client() + " render '" + file.string() + "' -o '" + (dir / "out.png").string() + "'");
    };
    const auto ok = render(good);
    ASSERT_EQ(ok.exit_code, 0) << ok.output;
    EXPECT_THAT(ok.output, ::testing::Not(HasSubstr("validation")));

    test::write_file(dir / "truncated.btfm", bytes.substr(0, bytes.size() / 2));
    auto r = render(dir / "truncated.btfm");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("truncated.btfm"));
    EXPECT_THAT(r.output, HasSubstr("error:"));

    std::string version = bytes;
    version[8] = 7;
    test::write_file(dir / "version.btfm", version);
    r = render(dir / "version.btfm");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("version"));

    // The header's finest level claims 17 texels across: the level sizes no longer halve, and the
    // checksum is right, so the size check is what speaks.
    std::string sizes = bytes;
    const auto at = sizes.find("\"width\": 16");
    ASSERT_NE(at, std::string::npos);
    sizes.replace(at, 11, "\"width\": 17");
    rewrite_checksum(sizes);
    test::write_file(dir / "sizes.btfm", sizes);
    r = render(dir / "sizes.btfm");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("sizes.btfm"));

    test::write_file(dir / "empty.btfm", "");
    r = render(dir / "empty.btfm");
    EXPECT_EQ(r.exit_code, 1) << r.output;

    r = render(dir / "missing.btfm");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("missing.btfm"));
}

// --filter auto (the default) takes the filter the model records (model_filter.h, kViewerFilterKey),
// texel filtering where it records none; an asked-for filter wins; a wrong name is refused before
// anything is loaded.
TEST_F(ViewerRender, TheDefaultFilterIsTheOneTheModelRecommends) {
    test::TempDir dir;
    auto render = [&](const ModelFile& m, const std::string& options) {
        write_model(dir / "m.btfm", m);
        const auto r = test::run_command(client() + " render '" + (dir / "m.btfm").string() +
                                         "' --texel-space --offset 0.5,0.25 --magnify 2 --light 30,60 --view 45,200 -o '" +
                                         (dir / "out.exr").string() + "'" + options);
        EXPECT_EQ(r.exit_code, 0) << r.output;
        return read_image_rgb(dir / "out.exr").pixels;
    };
    ModelFile m = model();
    m.fit.erase(kViewerFilterKey);
    const auto texels = render(m, " --filter texels"), parameters = render(m, " --filter parameters");
    ASSERT_NE(texels, parameters) << "the fit's neighbours differ: the two paths must differ between them";
    EXPECT_EQ(render(m, ""), texels) << "no recommendation: texel filtering";
    m.fit[kViewerFilterKey] = "parameters";
    EXPECT_EQ(render(m, ""), parameters);
    EXPECT_EQ(render(m, " --filter auto"), parameters);
    EXPECT_EQ(render(m, " --filter texels"), texels);
    m.fit[kViewerFilterKey] = "some-future-filter";
    EXPECT_EQ(render(m, ""), texels) << "an unknown recommendation falls back to the default";
    const auto bad = test::run_command(client() + " render '" + (dir / "absent.btfm").string() + "' -o '" +
                                       (dir / "out.png").string() + "' --filter bilinear");
    EXPECT_EQ(bad.exit_code, 2) << bad.output;
    EXPECT_THAT(bad.output, HasSubstr("--filter must be 'auto', 'parameters' or 'texels', got 'bilinear'"));
}

// --repeat N repeats the material N times across the mesh; --tile, its old name, still does, with a note.
TEST_F(ViewerRender, RepeatAndItsOldNameTileRepeatTheMaterial) {
    test::TempDir dir;
    write_model(dir / "m.btfm", model());
    auto render = [&](const std::string& options, const std::string& note = {}) {
        const auto r = test::run_command(client() + " render '" + (dir / "m.btfm").string() + "' --size 96x64 -o '" +
                                         (dir / "out.exr").string() + "'" + options);
        EXPECT_EQ(r.exit_code, 0) << r.output;
        if (!note.empty()) {
            EXPECT_THAT(r.output, HasSubstr(note));
        }
        return read_image_rgb(dir / "out.exr").pixels;
    };
    const auto once = render(""), thrice = render(" --repeat 3");
    EXPECT_NE(once, thrice);
    EXPECT_EQ(render(" --repeat 1"), once);
    EXPECT_EQ(render(" --tile 3", "--tile is now --repeat"), thrice);
}

TEST_F(ViewerRender, ModelsOverTheDeviceLimitsAreRefusedClearly) {
    // A valid file whose finest level is wider than any 2-D image the device can hold.
    const uint32_t too_wide = ctx_->limits().maxImageDimension2D * 2;
    ModelFile wide;
    wide.shape = {1, 1, Reparam::halfway};
    for (uint32_t w = too_wide; w >= 1; w /= 2) {
        ModelLevel l;
        l.width = w, l.height = 1;
        l.planes = params_to_planes(wide.shape, std::vector<double>(std::size_t{w} * wide.shape.param_count(), 0.5), w);
        wide.levels.push_back(std::move(l));
    }
    EXPECT_THAT(test::error_of([&] { ModelTextures t(*ctx_, wide); }), HasSubstr("this device allows"));
    test::TempDir dir;
    write_model(dir / "wide.btfm", wide);
    const auto r = test::run_command(client() + " render '" + (dir / "wide.btfm").string() + "' -o '" +
                                     (dir / "out.png").string() + "'");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("this device allows"));
    // The device is still fine afterwards.
    const ModelTextures textures(*ctx_, model());
    OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::unorm8);
    EXPECT_EQ(renderer.render_texel_space({}).width, model().levels[0].width);
}

// A model of random parameters (seeded) over size x size texels down to 1x1.
ModelFile random_model(const ModelShape& shape, uint32_t size, Precision precision, uint32_t seed) {
    ModelFile m;
    m.shape = shape;
    m.precision = precision;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (uint32_t s = size; s >= 1; s /= 2) {
        ModelLevel l;
        l.width = l.height = s;
        std::vector<double> params(std::size_t{s} * s * shape.param_count());
        for (double& p : params) p = 2 * u(rng);
        l.planes = params_to_planes(shape, params, std::size_t{s} * s);
        m.levels.push_back(std::move(l));
    }
    return m;
}

TEST_F(ViewerRender, EveryShaderVariantAndPrecisionMatchesTheCpuTwin) {
    test::TempDir dir;
    uint32_t seed = 1;
    for (const ModelShape shape : {ModelShape{3, 1, Reparam::optimal}, ModelShape{5, 2, Reparam::mirror},
                                   ModelShape{2, 3, Reparam::halfway}, ModelShape{4, 4, Reparam::optimal},
                                   ModelShape{3, 4, Reparam::mirror}})
        for (const Precision precision : {Precision::fp32, Precision::fp16}) {
            // Through the file, so that fp16 models hold what the file holds.
            write_model(dir / "m.btfm", random_model(shape, 8, precision, seed++));
            const ModelFile m = read_model(dir / "m.btfm");
            const ModelTextures textures(*ctx_, m);
            OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::float32);
            for (const auto& [wi, wo] : {std::pair{Angles{30, 20}, Angles{60, 250}}, std::pair{Angles{75, 300}, Angles{5, 90}}})
                for (uint32_t level = 0; level < m.levels.size(); level += 2) {
                    const Vec3 light = direction_from_angles(wi), view = direction_from_angles(wo);
                    const auto image = renderer.render_texel_space({light, view, level, 1.0});
                    for (uint32_t y = 0; y < image.height; ++y)
                        for (uint32_t x = 0; x < image.width; ++x) {
                            const glm::dvec3 twin = viewer::predict_texel(m, level, x, y, light, view);
                            for (int c = 0; c < 3; ++c)
                                ASSERT_NEAR(image.rgba[(std::size_t{y} * image.width + x) * 4 + std::size_t(c)], twin[c],
                                            2e-5 + 1e-4 * std::abs(twin[c]))
                                    << shape.describe() << " " << precision_name(precision) << " level " << level << " texel "
                                    << x << "," << y;
                        }
                }
        }
}

TEST_F(ViewerRender, LinearModelsAreSrgbEncodedOnEightBitTargets) {
    ModelFile linear = model();
    linear.color = "srgb-decoded";
    const ModelTextures textures(*ctx_, linear);
    OffscreenRenderer float_target(*ctx_, textures, TargetPrecision::float32), byte_target(*ctx_, textures, TargetPrecision::unorm8);
    const TexelSpaceSettings settings{direction_from_angles({20, 40}), direction_from_angles({10, 200}), 0, 1.0};
    expect_srgb_encoded(float_target.render_texel_space(settings), byte_target.render_texel_space(settings));
}

using test::identity_map;
using test::scrambled_map;

double largest_difference(const viewer::RenderedImage& a, const viewer::RenderedImage& b) {
    EXPECT_EQ(a.rgba.size(), b.rgba.size());
    double largest = 0;
    for (std::size_t i = 0; i < std::min(a.rgba.size(), b.rgba.size()); ++i)
        largest = std::max(largest, double(std::abs(a.rgba[i] - b.rgba[i])));
    return largest;
}

TEST_F(ViewerRender, AMapOfTheExemplarAsItIsShowsWhatRepeatShows) {
    // A 2x2 copy of the exemplar through the map against the model repeated twice: the same surface
    // coordinates, the same level of detail, on a plane and on a sphere (derivatives varying), with
    // both filters.
    const ModelLevel& finest = model().levels[0];
    const TextureMap map = identity_map(finest.width, finest.height, 2, 2);
    const ModelTextures plain(*ctx_, model()), mapped(*ctx_, model(), viewer::TextureValues::as_model, &map);
    EXPECT_FALSE(plain.mapped());
    EXPECT_TRUE(mapped.mapped());
    for (const char* mesh_name : {"plane", "sphere"}) {
        const viewer::GpuMesh mesh(*ctx_, viewer::load_mesh(mesh_name));
        for (ModelFilter filter : kModelFilters) {
            OffscreenRenderer a(*ctx_, plain, TargetPrecision::float32, filter), b(*ctx_, mapped, TargetPrecision::float32, filter);
            SceneSettings repeated, through_map;
            repeated.tiling = 2;
            repeated.camera = through_map.camera = {60, 250, 2.5};
            const auto expected = a.render_scene(mesh, repeated, 160, 120), shown = b.render_scene(mesh, through_map, 160, 120);
            double lit = 0;
            for (std::size_t i = 0; i < expected.rgba.size(); i += 4) lit += expected.rgba[i] > 0;
            EXPECT_GT(lit, 0.1 * 160 * 120) << mesh_name;
            // Float rounding of the coordinates (u x 2 against (x mod 16 + fraction) / 16) only.
            EXPECT_LT(largest_difference(expected, shown), 2e-3) << mesh_name << " " << model_filter_name(filter);
        }
    }
}

TEST_F(ViewerRender, TexelSpaceThroughAMapEqualsTheTwin) {
    // Every map texel naming a random exemplar texel: each pixel shows the exemplar at the coordinates
    // map_lookup gives (the map's texel, the position within it carried over), filtered as the
    // model's own; at a level and between levels, between texels (magnified, offset), both filters.
    const TextureMap map = scrambled_map(model().levels[0].width, model().levels[0].height, 24, 20, 5);
    const ModelTextures textures(*ctx_, model(), viewer::TextureValues::as_model, &map);
    const Vec3 wi = direction_from_angles({35, 80}), wo = direction_from_angles({20, 300});
    for (ModelFilter filter : kModelFilters) {
        OffscreenRenderer renderer(*ctx_, textures, TargetPrecision::float32, filter);
        for (const auto& [level, between] : {std::pair{0u, 0.0}, std::pair{1u, 0.5}}) {
            TexelSpaceSettings settings{wi, wo, level, 1.0};
            settings.offset_x = 0.25, settings.offset_y = -0.125, settings.magnification = 2, settings.between_levels = between;
            const auto image = renderer.render_texel_space(settings);
            ASSERT_EQ(image.width, 2 * map.width);
            ASSERT_EQ(image.height, 2 * map.height);
            double worst = 0;
            for (uint32_t py = 0; py < image.height; ++py)
                for (uint32_t px = 0; px < image.width; ++px) {
                    const double u = ((px + 0.5) / 2 + settings.offset_x) / map.width;
                    const double v = ((py + 0.5) / 2 + settings.offset_y) / map.height;
                    const ExemplarCoordinates e = map_lookup(map, u, v);
                    const Vec3 twin = filtered_model_value(model(), filter, e.u, e.v, level + between, wi, wo);
                    for (int c = 0; c < 3; ++c) {
                        const double rendered = image.rgba[(std::size_t{py} * image.width + px) * 4 + std::size_t(c)];
                        const double tolerance = filter == ModelFilter::texels ? 2e-5 + 1e-4 * std::abs(twin[c])
                                                                               : 2e-4 + 2e-3 * std::abs(twin[c]);
                        ASSERT_NEAR(rendered, twin[c], tolerance) << model_filter_name(filter) << " level " << level << " + "
                                                                  << between << " pixel " << px << "," << py << " channel " << c;
                        worst = std::max(worst, std::abs(rendered - twin[c]));
                    }
                }
            std::printf("through a 24x20 map, %s, level %u + %.1f: largest difference from the twin %.2g\n",
                        std::string(model_filter_name(filter)).c_str(), level, between, worst);
        }
    }
}

TEST_F(ViewerRender, ThroughAMapTheLevelOfDetailIsTheSurfacesNotTheMapJumps) {
    // Each level uniform (one texel's parameters everywhere) but the levels unlike each other: what a
    // pixel shows then depends only on its level of detail. A scrambled map must show what the
    // exemplar as it is shows, on a plane seen at a grazing angle (LODs from below 0 to the coarse
    // levels): a LOD taken from the map's jumping exemplar coordinates would pick coarse levels along
    // every map seam.
    ModelFile levels = model();
    for (std::size_t l = 0; l < levels.levels.size(); ++l) {
        ModelLevel& level = levels.levels[l];
        const std::vector<double> one = texel_planes(model(), l, 0, 0);
        const std::size_t texels = std::size_t{level.width} * level.height;
        for (std::size_t p = 0; p < one.size(); ++p)
            for (std::size_t t = 0; t < texels; ++t) level.planes[(p / 4) * texels * 4 + t * 4 + p % 4] = float(one[p]);
        ASSERT_EQ(texel_planes(levels, l, level.width - 1, level.height - 1), one);
    }
    const ModelLevel& finest = levels.levels[0];
    const TextureMap as_it_is = identity_map(finest.width, finest.height, 8, 8);
    const TextureMap scrambled = scrambled_map(finest.width, finest.height, 8 * finest.width, 8 * finest.height, 9);
    const ModelTextures a(*ctx_, levels, viewer::TextureValues::as_model, &as_it_is),
        b(*ctx_, levels, viewer::TextureValues::as_model, &scrambled);
    const viewer::GpuMesh plane(*ctx_, viewer::make_plane());
    SceneSettings scene;
    scene.camera = {78, 270, 2.2};
    scene.light = {30, 270, 3};
    for (ModelFilter filter : kModelFilters) {
        OffscreenRenderer ra(*ctx_, a, TargetPrecision::float32, filter), rb(*ctx_, b, TargetPrecision::float32, filter);
        const auto expected = ra.render_scene(plane, scene, 200, 150), shown = rb.render_scene(plane, scene, 200, 150);
        EXPECT_LT(largest_difference(expected, shown), 2e-3) << model_filter_name(filter);
    }
    // The test sees what it should: the levels show differently (else any LOD would pass).
    const ModelTextures plain(*ctx_, levels);
    OffscreenRenderer near(*ctx_, plain, TargetPrecision::float32), far(*ctx_, plain, TargetPrecision::float32);
    TexelSpaceSettings settings{direction_from_angles({30, 0}), direction_from_angles({30, 180}), 0, 1.0};
    const auto finest_image = near.render_texel_space(settings);
    settings.level = 2;
    const auto coarse_image = far.render_texel_space(settings);
    EXPECT_GT(std::abs(finest_image.rgba[0] - coarse_image.rgba[0]) + std::abs(finest_image.rgba[1] - coarse_image.rgba[1]), 1e-2);
}

TEST_F(ViewerRender, RenderTakesATextureMapAndRefusesOneOfAnotherModel) {
    test::TempDir dir;
    write_model(dir / "m.btfm", model());
    const ModelLevel& finest = model().levels[0];
    const std::string base = client() + " render '" + (dir / "m.btfm").string() + "' --size 64x48 -o '" + (dir / "out.exr").string() + "'";
    TextureMapFile file{scrambled_map(finest.width, finest.height, 40, 40, 3), model().source_name, model().source_key, 1, 0.5, true};
    write_texture_map(dir / "map.exr", file);
    const auto ok = test::run_command(base + " --texture-map '" + (dir / "map.exr").string() + "'");
    ASSERT_EQ(ok.exit_code, 0) << ok.output;
    EXPECT_THAT(ok.output, HasSubstr("through"));
    EXPECT_THAT(ok.output, HasSubstr("(40x40)"));
    const auto mapped = read_image_rgb(dir / "out.exr").pixels;
    const auto texel = test::run_command(base + " --texel-space --texture-map '" + (dir / "map.exr").string() + "'");
    ASSERT_EQ(texel.exit_code, 0) << texel.output;
    EXPECT_THAT(texel.output, HasSubstr("out.exr: 40x40"));
    ASSERT_EQ(test::run_command(base).exit_code, 0);
    EXPECT_NE(read_image_rgb(dir / "out.exr").pixels, mapped);

    // A map of a model of another size, of another dataset, a file that is no map, no file.
    TextureMapFile other = file;
    other.map = scrambled_map(finest.width / 2, finest.height, 40, 40, 3);
    write_texture_map(dir / "other.exr", other);
    auto refused = test::run_command(base + " --texture-map '" + (dir / "other.exr").string() + "'");
    EXPECT_NE(refused.exit_code, 0);
    EXPECT_THAT(refused.output, HasSubstr(cat("a map of a ", finest.width / 2, "x", finest.height, " model")));
    other = file;
    other.source_key = "not-this-key";
    write_texture_map(dir / "other.exr", other);
    refused = test::run_command(base + " --texture-map '" + (dir / "other.exr").string() + "'");
    EXPECT_NE(refused.exit_code, 0);
    if (!model().source_key.empty()) {
        EXPECT_THAT(refused.output, HasSubstr("a map of a model of another dataset"));
    }
    refused = test::run_command(base + " --texture-map '" + (dir / "m.btfm").string() + "'");
    EXPECT_NE(refused.exit_code, 0);
    EXPECT_THAT(refused.output, HasSubstr("m.btfm"));
    refused = test::run_command(base + " --texture-map '" + (dir / "none.exr").string() + "'");
    EXPECT_NE(refused.exit_code, 0);
    EXPECT_THAT(refused.output, HasSubstr("none.exr: no such file"));
    // The renderer's own check, for callers of the library.
    const TextureMap wrong = scrambled_map(finest.width, finest.height + 1, 8, 8, 1);
    EXPECT_THAT(test::error_of([&] { ModelTextures t(*ctx_, model(), viewer::TextureValues::as_model, &wrong); }),
                HasSubstr("cannot map this"));
}

TEST(ViewerContext, MissingExtensionsAreNamed) {
    vk::ContextOptions o = graphics_context();
    o.device_extensions = {"VK_KHR_no_such_extension"};
    EXPECT_THAT(test::error_of([&] { vk::Context c(o); }), HasSubstr("lacks the extension VK_KHR_no_such_extension"));
    o.device_extensions.clear();
    o.instance_extensions = {"VK_KHR_no_such_surface"};
    EXPECT_THAT(test::error_of([&] { vk::Context c(o); }), HasSubstr("lacks the instance extension VK_KHR_no_such_surface"));
}

}  // namespace
}  // namespace btf
