// Readers and the level store on real captures from the shared data folder (BTF_SHARED_DATA):
// the Bonn corduroy decoded at reduced size, and the DiLiGenT ball read through a manifest. Skipped,
// saying so, where the data is absent.
#include <cstring>
#include <fstream>

#include <Imath/half.h>
#include <nlohmann/json.hpp>

#include <gtest/gtest.h>

#include "base/error.h"
#include "data/dataset.h"
#include "data/level_store.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using test::TempDir;

// Just enough of the .npy format for the decoder's float32 C-order output (a hand-written reader:
// a test fixture, not worth a dependency).
std::vector<float> read_npy_f32(const fs::path& file, std::vector<std::size_t>& shape) {
    std::ifstream in(file, std::ios::binary);
    char magic[8];
    in.read(magic, 8);
    EXPECT_EQ(std::memcmp(magic, "\x93NUMPY", 6), 0);
    uint16_t header_len = 0;
    in.read(reinterpret_cast<char*>(&header_len), 2);
    std::string header(header_len, ' ');
    in.read(header.data(), header_len);
    EXPECT_NE(header.find("'<f4'"), std::string::npos) << header;
    EXPECT_NE(header.find("'fortran_order': False"), std::string::npos) << header;
    const auto open = header.find('(', header.find("shape")), close = header.find(')', open);
    std::stringstream dims(header.substr(open + 1, close - open - 1));
    std::string d;
    std::size_t count = 1;
    shape.clear();
    while (std::getline(dims, d, ','))
        if (d.find_first_not_of(' ') != std::string::npos) count *= shape.emplace_back(std::stoul(d));
    std::vector<float> data(count);
    in.read(reinterpret_cast<char*>(data.data()), std::streamsize(count * sizeof(float)));
    EXPECT_TRUE(in.good());
    return data;
}

void decode_corduroy(const fs::path& out, int size, const std::string& format) {
    const fs::path script = test::shared_tools_dir() / "ubo2003_pca_decode.py";
    ASSERT_TRUE(fs::exists(script)) << script;
    const auto r = test::run_command(test::python_with_numpy() + " '" + script.string() + "' '" +
                                     (test::shared_data_dir() / "ubo2003-pca" / "corduroy").string() + "' --size " +
                                     std::to_string(size) + " --format " + format + " --out '" + out.string() + "'");
    ASSERT_EQ(r.exit_code, 0) << r.output;
}

TEST(SharedData, DecodedCorduroyReadsInBonnOrder) {
    BTF_REQUIRE_SHARED_DATA("ubo2003-pca/corduroy");
    TempDir dir;
    decode_corduroy(dir / "png", 16, "png");
    decode_corduroy(dir / "npy", 16, "npy");
    if (HasFatalFailure()) return;

    const Dataset d = Dataset::open(dir / "png");
    EXPECT_EQ(d.format(), DatasetFormat::bonn);
    EXPECT_EQ(d.width(), 16u);
    EXPECT_EQ(d.height(), 16u);
    ASSERT_EQ(d.sample_count(), 6561u);
    ASSERT_TRUE(d.is_grid());
    const DirectionSet bonn = DirectionSet::bonn81();
    for (std::size_t i = 0; i < 81; ++i) {
        EXPECT_LT(glm::length(d.lights()[i] - bonn[i]), 1e-9) << "light " << i;
        EXPECT_LT(glm::length(d.views()[i] - bonn[i]), 1e-9) << "view " << i;
    }

    // The decoder's float array [view, light, y, x, rgb] is the same data before 8-bit quantisation:
    // sample (view, light) of the reader must be that array's (view, light) image.
    std::vector<std::size_t> shape;
    const auto npy = read_npy_f32(dir / "npy" / "btf.npy", shape);
    ASSERT_EQ(shape, (std::vector<std::size_t>{81, 81, 16, 16, 3}));
    double worst = 0;
    for (std::size_t s : {std::size_t{0}, std::size_t{1}, std::size_t{80}, std::size_t{81}, std::size_t{3321},
                          std::size_t{6560}}) {
        const Image image = d.read_image(s);
        const std::size_t v = d.samples()[s].view, l = d.samples()[s].light;
        EXPECT_EQ(s, v * 81 + l);
        for (std::size_t k = 0; k < image.pixels.size(); ++k)
            worst = std::max(worst, double(std::abs(image.pixels[k] - npy[(v * 81 + l) * 16 * 16 * 3 + k])));
    }
    EXPECT_LE(worst, 0.5 / 255 + 1e-6) << "8-bit PNG vs float decode";

    // Through the level store: level 0 is the images, the pyramid goes down to 1x1.
    const LevelStore store = LevelStore::build(d, dir / "store", {});
    EXPECT_EQ(store.level_count(), 5u);
    const Image stored = store.sample_image(0, 3321), direct = d.read_image(3321);
    for (std::size_t k = 0; k < stored.pixels.size(); ++k)
        ASSERT_EQ(stored.pixels[k], float(Imath::half(direct.pixels[k])));
}

TEST(SharedData, DiligentBallThroughAManifest) {
    BTF_REQUIRE_SHARED_DATA("diligent-ball");
    const fs::path ball = test::shared_data_dir() / "diligent-ball";
    std::ifstream lights_in(ball / "light_directions.txt"), intensities_in(ball / "light_intensities.txt");
    nlohmann::json samples = nlohmann::json::array();
    std::vector<Vec3> lights, intensities;
    for (double x, y, z; lights_in >> x >> y >> z;) lights.emplace_back(x, y, z);
    for (double r, g, b; intensities_in >> r >> g >> b;) intensities.emplace_back(r, g, b);
    ASSERT_EQ(lights.size(), 96u);
    ASSERT_EQ(intensities.size(), 96u);
    for (std::size_t i = 0; i < lights.size(); ++i) {
        char name[16];
        std::snprintf(name, sizeof name, "%03zu.png", i + 1);
        samples.push_back({{"image", (ball / name).string()},
                           {"light", {lights[i].x, lights[i].y, lights[i].z}},
                           {"view", {0, 0, 1}},
                           {"intensity", {intensities[i].x, intensities[i].y, intensities[i].z}}});
    }
    TempDir dir;
    test::write_file(dir / "ball.json",
                     nlohmann::json{{"format", "btf-manifest"}, {"version", 1}, {"samples", samples}}.dump());
    const Dataset d = Dataset::open(dir / "ball.json");
    EXPECT_EQ(d.format(), DatasetFormat::manifest);
    EXPECT_EQ(d.width(), 142u);
    EXPECT_EQ(d.height(), 142u);
    ASSERT_EQ(d.sample_count(), 96u);
    EXPECT_EQ(d.lights().size(), 96u);
    EXPECT_EQ(d.views().size(), 1u);
    for (std::size_t i = 0; i < 96; ++i) EXPECT_LT(glm::length(d.light_of(i) - glm::normalize(lights[i])), 1e-12);

    // 16-bit linear values divided by the light's intensity.
    const Image raw = read_image_rgb(ball / "050.png");
    const Image image = d.read_image(49);
    for (uint32_t c = 0; c < 3; ++c)
        EXPECT_NEAR(image.at(71, 71, c), raw.at(71, 71, c) / intensities[49][c], 1e-6);
    EXPECT_GT(raw.at(71, 71, 0), 0.01f) << "the ball's centre is lit";

    const LevelStore store = LevelStore::build(d, dir / "store", {});
    EXPECT_EQ(store.level_count(), 8u);  // 142, 71, 35, 17, 8, 4, 2, 1
    EXPECT_EQ(store.level_size(7).width, 1u);
}

}  // namespace
}  // namespace btf
