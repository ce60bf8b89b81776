// The model file (proto/model-format.md): planes round trip, file round trip in both precisions,
// and every kind of bad file rejected with a message that names the problem.
#include "model/model_file.h"

#include <cstring>
#include <fstream>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <xxhash.h>

#include "base/error.h"
#include "data/pyramid.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

ModelFile make_model(const ModelShape& shape, uint32_t width, uint32_t height, std::vector<std::vector<double>>* params_out = nullptr) {
    ModelFile m;
    m.shape = shape;
    m.source_name = "test";
    m.source_key = "0123";
    m.fit = {{"c_smooth", 0.1}};
    std::mt19937_64 rng(width * 31 + height);
    std::normal_distribution<double> n(0, 0.5);
    for (const LevelSize s : pyramid_level_sizes(width, height)) {
        ModelLevel level;
        level.width = s.width, level.height = s.height, level.rms = 0.01 * s.width;
        std::vector<double> params;
        for (std::size_t t = 0; t < s.texel_count(); ++t) {
            auto p = default_params(shape);
            for (double& v : p) v += n(rng);
            params.insert(params.end(), p.begin(), p.end());
        }
        level.planes = params_to_planes(shape, params, s.texel_count());
        if (params_out) params_out->push_back(params);
        m.levels.push_back(std::move(level));
    }
    return m;
}

std::vector<char> bytes_of(const fs::path& f) {
    std::ifstream in(f, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& f, const std::vector<char>& b, bool fix_checksum) {
    std::vector<char> out = b;
    if (fix_checksum) {
        const uint64_t c = XXH3_64bits(out.data(), out.size() - 8);
        std::memcpy(out.data() + out.size() - 8, &c, 8);
    }
    std::ofstream o(f, std::ios::binary);
    o.write(out.data(), std::streamsize(out.size()));
}

TEST(ModelFile, PlanesHoldTheSameModelAsTheParameters) {
    for (Reparam r : {Reparam::optimal, Reparam::mirror}) {
        const ModelShape shape{4, 3, r};
        std::vector<std::vector<double>> params;
        const ModelFile m = make_model(shape, 3, 2, &params);
        EXPECT_EQ(model_plane_count(shape), 1u + 4u * 4u);
        const auto back = planes_to_params(shape, m.levels[0].planes, 6);
        const Vec3 wi = direction_from_angles({30, 40}), wo = direction_from_angles({50, 200});
        for (std::size_t t = 0; t < 6; ++t) {
            const auto a = srbf_predict(shape, params[0].data() + t * shape.param_count(), wi, wo);
            const auto b = srbf_predict(shape, back.data() + t * shape.param_count(), wi, wo);
            for (std::size_t c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-5 * (1 + std::abs(a[c])));
        }
    }
}

TEST(ModelFile, RoundTripsInBothPrecisions) {
    test::TempDir dir;
    const ModelFile m = make_model({5, 2, Reparam::halfway}, 7, 4);
    for (Precision p : {Precision::fp32, Precision::fp16}) {
        ModelFile w = m;
        w.precision = p;
        const fs::path file = dir / cat("m-", precision_name(p), ".btfm");
        write_model(file, w);
        EXPECT_EQ(fs::file_size(file), model_file_bytes(w));
        const ModelFile r = read_model(file);
        // as_stored: what reading the file gives, without the file.
        const ModelFile stored = as_stored(w);
        for (std::size_t l = 0; l < r.levels.size(); ++l) EXPECT_EQ(stored.levels[l].planes, r.levels[l].planes) << "level " << l;
        if (p == Precision::fp16) {
            EXPECT_NE(stored.levels[0].planes, m.levels[0].planes) << "fp16 must round";
        }
        EXPECT_EQ(r.shape.lobes, 5u);
        EXPECT_EQ(r.shape.modes, 2u);
        EXPECT_EQ(r.shape.reparam, Reparam::halfway);
        EXPECT_EQ(r.precision, p);
        EXPECT_EQ(r.source_name, "test");
        EXPECT_EQ(r.fit["c_smooth"], 0.1);
        ASSERT_EQ(r.levels.size(), 3u);  // 7x4, 3x2, 1x1
        for (std::size_t l = 0; l < r.levels.size(); ++l) {
            EXPECT_EQ(r.levels[l].width, m.levels[l].width);
            EXPECT_DOUBLE_EQ(r.levels[l].rms, m.levels[l].rms);
            for (std::size_t i = 0; i < r.levels[l].planes.size(); ++i) {
                const float expected = m.levels[l].planes[i];
                if (p == Precision::fp32) ASSERT_EQ(r.levels[l].planes[i], expected);
                else ASSERT_NEAR(r.levels[l].planes[i], expected, 1e-3 * (1 + std::abs(expected)));
            }
        }
    }
}

TEST(ModelFile, BadFilesAreRejectedSayingWhy) {
    test::TempDir dir;
    const ModelFile m = make_model({2, 1, Reparam::optimal}, 4, 4);
    const fs::path good = dir / "good.btfm", bad = dir / "bad.btfm";
    write_model(good, m);
    const auto bytes = bytes_of(good);
    auto error_reading = [&](const std::vector<char>& b, bool fix_checksum) {
        write_bytes(bad, b, fix_checksum);
        return test::error_of([&] { read_model(bad); });
    };
    EXPECT_THAT(error_reading({bytes.begin(), bytes.begin() + 10}, false), HasSubstr("truncated"));
    EXPECT_THAT(error_reading({bytes.begin(), bytes.end() - 100}, false), HasSubstr("truncated in level"));
    auto magic = bytes;
    magic[0] = 'X';
    EXPECT_THAT(error_reading(magic, true), HasSubstr("bad magic"));
    auto version = bytes;
    version[8] = 9;
    EXPECT_THAT(error_reading(version, true), HasSubstr("format version 9 is not supported"));
    auto corrupt = bytes;
    corrupt[bytes.size() - 20] ^= 0x40;
    EXPECT_THAT(error_reading(corrupt, false), HasSubstr("checksum mismatch"));
    // A header that contradicts itself (checksum recomputed, so only validation can catch it).
    std::string text(bytes.begin(), bytes.end());
    const auto at = text.find("\"planes\": 5");  // 1 + J (1 + K) for J = 2, K = 1
    ASSERT_NE(at, std::string::npos);
    text.replace(at, 11, "\"planes\": 6");
    EXPECT_THAT(error_reading({text.begin(), text.end()}, true), HasSubstr("planes"));
    auto trailing = bytes;
    trailing.insert(trailing.end() - 8, 16, '\0');
    EXPECT_THAT(error_reading(trailing, true), HasSubstr("unexpected bytes"));
    EXPECT_THAT(test::error_of([&] { read_model(dir / "absent.btfm"); }), HasSubstr("cannot open"));

    // Models that must not be written.
    ModelFile halving = m;
    halving.levels[1].width = 3;
    EXPECT_THAT(test::error_of([&] { write_model(dir / "x.btfm", halving); }), HasSubstr("not half of level 0"));
    ModelFile centre = m;
    centre.levels[0].planes[(2 * 16) * 4] = 3.0f;  // plane 2 (lobe 0, mode 0), texel 0: xi.x
    EXPECT_THAT(test::error_of([&] { write_model(dir / "x.btfm", centre); }), HasSubstr("must be unit"));
    ModelFile nan = m;
    nan.levels[0].planes[1] = std::nanf("");
    EXPECT_THAT(test::error_of([&] { write_model(dir / "x.btfm", nan); }), HasSubstr("not finite"));
    EXPECT_FALSE(fs::exists(dir / "x.btfm"));
}

}  // namespace
}  // namespace btf
