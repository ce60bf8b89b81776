// btf-client view as a user runs it, under Xvfb: a few hundred frames with the camera and the light
// moving, a screenshot of the last one read back from the swapchain, equal to the headless render of
// the same camera and light; and a clean exit with validation on (the test's environment sets
// BTF_VALIDATION=1).
#include <cmath>
#include <cstdio>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "base/error.h"
#include "model/model_file.h"
#include "offscreen.h"
#include "renderer.h"
#include "model/srbf_model.h"
#include "test_support.h"
#include "texture_map/texture_map.h"

namespace btf {
namespace {
using ::testing::HasSubstr;
using ::testing::Not;

std::string client() { return "'" + std::string(BTF_CLIENT_BINARY) + "'"; }

// A small model with spatially varying lobes: 32x32 to 4x4, J = 4, K = 2.
ModelFile small_model() {
    ModelFile m;
    m.shape = {4, 2, Reparam::optimal};
    const std::vector<double> base = default_params(m.shape);
    for (uint32_t s = 32; s >= 4; s /= 2) {
        ModelLevel level;
        level.width = level.height = s;
        std::vector<double> params;
        for (uint32_t y = 0; y < s; ++y)
            for (uint32_t x = 0; x < s; ++x) {
                std::vector<double> p = base;
                for (uint32_t j = 0; j < m.shape.lobes; ++j)
                    for (std::size_t c = 0; c < 3; ++c)
                        p[m.shape.lobe_offset(j) + c] = 0.3 + 0.25 * std::sin(0.4 * x * (j + 1) + 0.3 * y * double(c + 1));
                params.insert(params.end(), p.begin(), p.end());
            }
        level.planes = params_to_planes(m.shape, params, std::size_t{s} * s);
        m.levels.push_back(std::move(level));
    }
    return m;
}

TEST(ViewerWindow, RendersFramesUnderXvfbAndItsScreenshotEqualsTheHeadlessRender) {
    if (test::run_command("command -v xvfb-run").exit_code != 0) GTEST_SKIP() << "xvfb-run is not installed (Debian: xvfb)";
    test::TempDir dir;
    write_model(dir / "m.btfm", small_model());
    const std::string model = "'" + (dir / "m.btfm").string() + "'";
    // 300 frames, the camera and the light turning; frame i shows phi0 + i * spin.
    const int frames = 300;
    const double spin_camera = 0.9, spin_light = -0.7;
    const std::string scene = " --mesh sphere --repeat 2 --size 320x240";
    // Exact sampling: every frame the same as a headless render of its view (a moving progressive view's
    // frames each start an accumulation, at the window's own place in the tap numbers' sequence).
    const auto shown = test::run_command("xvfb-run -a -s '-screen 0 640x480x24' " + client() + " view " + model + scene +
                                         cat(" --sampling exact --frames ", frames, " --spin-camera ", spin_camera, " --spin-light ",
                                             spin_light) +
                                         " --screenshot '" + (dir / "shot.png").string() + "'");
    ASSERT_EQ(shown.exit_code, 0) << shown.output;
    EXPECT_THAT(shown.output, HasSubstr("screenshot"));
    EXPECT_THAT(shown.output, Not(HasSubstr("validation")));

    char view[64], light[64];
    std::snprintf(view, sizeof view, "45,%.17g", 270 + (frames - 1) * spin_camera);
    std::snprintf(light, sizeof light, "40,%.17g", 315 + (frames - 1) * spin_light);
    const auto headless = test::run_command(client() + " render " + model + scene + " --view " + view + " --light " + light +
                                            " -o '" + (dir / "headless.png").string() + "'");
    ASSERT_EQ(headless.exit_code, 0) << headless.output;
    EXPECT_THAT(headless.output, Not(HasSubstr("validation")));

    const auto a = viewer::read_image(dir / "shot.png"), b = viewer::read_image(dir / "headless.png");
    ASSERT_EQ(a.width, 320u);
    ASSERT_EQ(a.height, 240u);
    ASSERT_EQ(b.rgba.size(), a.rgba.size());
    double largest = 0, lit = 0;
    for (std::size_t i = 0; i < a.rgba.size(); ++i) {
        largest = std::max(largest, double(std::abs(a.rgba[i] - b.rgba[i])));
        if (i % 4 != 3) lit += a.rgba[i] > 0;
    }
    EXPECT_LE(largest, 1.0 / 255 + 1e-6);
    EXPECT_GT(lit, 0.1 * 320 * 240);  // the sphere is there and lit

    // The default, progressive, in motion: single frames, each noisy but unbiased (its mean over the
    // image that of the exact frame), and each with other tap numbers (two runs of 1 and 2 frames end
    // on the same view and differ).
    auto moving = [&](int n, const char* file) {
        const auto r = test::run_command("xvfb-run -a -s '-screen 0 640x480x24' " + client() + " view " + model + scene +
                                         cat(" --frames ", n, " --view 45,", 270 - (n - 1) * spin_camera, " --spin-camera ", spin_camera) +
                                         " --screenshot '" + (dir / file).string() + "'");
        EXPECT_EQ(r.exit_code, 0) << r.output;
        EXPECT_THAT(r.output, Not(HasSubstr("validation")));
        return viewer::read_image(dir / file);
    };
    const auto first = moving(1, "one.png"), second = moving(2, "two.png");
    const auto exact = test::run_command(client() + " render " + model + scene + " -o '" + (dir / "exact.png").string() + "'");
    ASSERT_EQ(exact.exit_code, 0) << exact.output;
    const auto reference = viewer::read_image(dir / "exact.png");
    ASSERT_EQ(first.rgba.size(), reference.rgba.size());
    ASSERT_EQ(second.rgba.size(), reference.rgba.size());
    double mean_first = 0, mean_exact = 0, apart = 0;
    for (std::size_t i = 0; i < reference.rgba.size(); ++i) {
        mean_first += first.rgba[i] / double(reference.rgba.size());
        mean_exact += reference.rgba[i] / double(reference.rgba.size());
        apart = std::max(apart, double(std::abs(first.rgba[i] - second.rgba[i])));
    }
    std::printf("moving progressive view: image mean %.4g against exact %.4g; largest change between two frames %.3g\n", mean_first,
                mean_exact, apart);
    EXPECT_NEAR(mean_first, mean_exact, 0.01);
    EXPECT_GT(apart, 0.05) << "a moving view's frames should draw other taps";
}

TEST(ViewerWindow, ShowsTheSurfaceThroughATextureMapAsTheHeadlessRenderDoes) {
    if (test::run_command("command -v xvfb-run").exit_code != 0) GTEST_SKIP() << "xvfb-run is not installed (Debian: xvfb)";
    test::TempDir dir;
    write_model(dir / "m.btfm", small_model());
    // A 96x64 map of the 32x32 model, its texels naming exemplar texels in a shuffled order.
    TextureMapFile map{{96, 64, 32, 32, {}}, "", "", 1, 0.5, true};
    for (uint32_t y = 0; y < 64; ++y)
        for (uint32_t x = 0; x < 96; ++x) map.map.coords.insert(map.map.coords.end(), {(x * 7 + y) % 32, (y * 5 + x / 3) % 32});
    write_texture_map(dir / "map.exr", map);
    const std::string model = "'" + (dir / "m.btfm").string() + "'";
    const std::string scene = " --mesh plane --size 240x180 --texture-map '" + (dir / "map.exr").string() + "'";
    const auto shown = test::run_command("xvfb-run -a -s '-screen 0 640x480x24' " + client() + " view " + model + scene +
                                         " --frames 3 --screenshot '" + (dir / "shot.png").string() + "'");
    ASSERT_EQ(shown.exit_code, 0) << shown.output;
    EXPECT_THAT(shown.output, Not(HasSubstr("validation")));
    // Three frames of a still view: the progressive average of three.
    const auto headless = test::run_command(client() + " render " + model + scene + " --sampling progressive --frames 3 -o '" +
                                            (dir / "headless.png").string() + "'");
    ASSERT_EQ(headless.exit_code, 0) << headless.output;
    const auto plain = test::run_command(client() + " render " + model + " --mesh plane --size 240x180 -o '" +
                                         (dir / "plain.png").string() + "'");
    ASSERT_EQ(plain.exit_code, 0) << plain.output;
    const auto a = viewer::read_image(dir / "shot.png"), b = viewer::read_image(dir / "headless.png"),
               c = viewer::read_image(dir / "plain.png");
    ASSERT_EQ(b.rgba.size(), a.rgba.size());
    ASSERT_EQ(c.rgba.size(), a.rgba.size());
    double largest = 0, from_plain = 0;
    for (std::size_t i = 0; i < a.rgba.size(); ++i) {
        largest = std::max(largest, double(std::abs(a.rgba[i] - b.rgba[i])));
        from_plain = std::max(from_plain, double(std::abs(a.rgba[i] - c.rgba[i])));
    }
    EXPECT_LE(largest, 1.0 / 255 + 1e-6);
    EXPECT_GT(from_plain, 0.1) << "the map should change what is shown";
}

// A still view converges: after more frames than it accumulates, the window shows the average of
// kProgressiveFrames frames (the headless progressive render of as many), which is the exact texels
// path's image to within a little of 8-bit rounding, while its single frames are not.
TEST(ViewerWindow, AStillViewConvergesToTheExactImage) {
    if (test::run_command("command -v xvfb-run").exit_code != 0) GTEST_SKIP() << "xvfb-run is not installed (Debian: xvfb)";
    test::TempDir dir;
    write_model(dir / "m.btfm", small_model());
    const std::string model = "'" + (dir / "m.btfm").string() + "'";
    const std::string scene = " --mesh plane --view 30,270 --distance 2.2 --size 200x160";
    const auto shown = test::run_command("xvfb-run -a -s '-screen 0 640x480x24' " + client() + " view " + model + scene +
                                         cat(" --frames ", viewer::kProgressiveFrames + 6, " --screenshot '") +
                                         (dir / "shot.png").string() + "'");
    ASSERT_EQ(shown.exit_code, 0) << shown.output;
    EXPECT_THAT(shown.output, Not(HasSubstr("validation")));
    auto render = [&](const std::string& options, const char* file) {
        const auto r = test::run_command(client() + " render " + model + scene + options + " -o '" + (dir / file).string() + "'");
        EXPECT_EQ(r.exit_code, 0) << r.output;
        return viewer::read_image(dir / file);
    };
    const auto shot = viewer::read_image(dir / "shot.png");
    const auto averaged = render(cat(" --sampling progressive --frames ", viewer::kProgressiveFrames), "averaged.png");
    const auto single = render(" --sampling progressive --frames 1", "single.png");
    const auto exact = render(" --sampling exact", "exact.png");
    ASSERT_EQ(shot.rgba.size(), averaged.rgba.size());
    ASSERT_EQ(shot.rgba.size(), exact.rgba.size());
    auto rms = [](const viewer::RenderedImage& a, const viewer::RenderedImage& b) {
        double sse = 0;
        for (std::size_t i = 0; i < a.rgba.size(); ++i) sse += std::pow(double(a.rgba[i]) - double(b.rgba[i]), 2);
        return std::sqrt(sse / double(a.rgba.size()));
    };
    double largest = 0;
    for (std::size_t i = 0; i < shot.rgba.size(); ++i) largest = std::max(largest, double(std::abs(shot.rgba[i] - averaged.rgba[i])));
    std::printf("still view: screenshot vs headless average largest %.3g; against exact: average RMS %.3g, one frame RMS %.3g\n",
                largest, rms(averaged, exact), rms(single, exact));
    EXPECT_LE(largest, 1.0 / 255 + 1e-6);
    EXPECT_LT(rms(averaged, exact), 0.25 * rms(single, exact));
    EXPECT_LT(rms(averaged, exact), 1.0 / 255);
}

TEST(ViewerWindow, WithoutADisplayItSaysSo) {
    test::TempDir dir;
    write_model(dir / "m.btfm", small_model());
    const auto r = test::run_command("env -u DISPLAY -u WAYLAND_DISPLAY " + client() + " view '" + (dir / "m.btfm").string() +
                                     "' --frames 1");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_THAT(r.output, HasSubstr("error:"));
}

}  // namespace
}  // namespace btf
