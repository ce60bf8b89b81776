// The benchmark driver keeps working: btf-bench runs its smoke matrix (bench/matrices/smoke.json, a few
// seconds of tiny fits) and writes well-formed results (CSV columns, JSON, the generated report with
// its plots), all numbers finite; --resume adds nothing to a finished run. Timings are not checked.
// Also the baselines' arithmetic on data with known answers (bench/baselines.h).
#include <cmath>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "baselines.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

std::string read_all(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

// RFC 4180 fields of one CSV text (quoted fields may hold commas, doubled quotes and newlines).
std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
    std::vector<std::vector<std::string>> rows(1);
    std::string field;
    bool quoted = false;
    for (std::size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (quoted) {
            if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') field += '"', ++i;
            else if (c == '"') quoted = false;
            else field += c;
        } else if (c == '"') quoted = true;
        else if (c == ',') rows.back().push_back(field), field.clear();
        else if (c == '\n') {
            rows.back().push_back(field), field.clear();
            rows.emplace_back();
        } else field += c;
    }
    if (rows.back().empty()) rows.pop_back();
    return rows;
}

bool finite_number(const json& v) { return v.is_number() && std::isfinite(v.get<double>()); }

TEST(BenchSmoke, RunsTheSmokeMatrixAndWritesWellFormedResults) {
    test::TempDir dir;
    const fs::path out = dir / "out";
    const std::string command = std::string("env -u BTF_BENCH_DATA '") + BTF_BENCH_BINARY + "' --matrix smoke --out '" + out.string() + "'";
    const test::CommandResult run = test::run_command(command);
    ASSERT_EQ(run.exit_code, 0) << run.output;

    // results.json: the run's metadata, every row with finite numbers, no errors.
    const json results = json::parse(read_all(out / "results.json"));
    for (const char* key : {"matrix", "device", "commit", "date", "host"}) {
        ASSERT_TRUE(results.contains(key)) << key;
        EXPECT_FALSE(results.at(key).get<std::string>().empty()) << key;
    }
    EXPECT_EQ(results.at("matrix"), "smoke");
    EXPECT_TRUE(results.at("complete").get<bool>());
    EXPECT_TRUE(results.at("not_run").empty()) << results.at("not_run").dump();
    const json& rows = results.at("rows");
    ASSERT_FALSE(rows.empty());
    std::set<std::string> methods, groups;
    for (const json& r : rows) {
        SCOPED_TRACE(r.dump().substr(0, 300));
        EXPECT_EQ(r.at("error"), "");
        methods.insert(r.at("method").get<std::string>());
        groups.insert(r.at("group").get<std::string>());
        for (const char* key : {"rms", "holdout_rms", "seconds", "bytes_per_texel"}) EXPECT_TRUE(finite_number(r.at(key))) << key;
        EXPECT_EQ(r.at("nonfinite"), 0);
        for (const char* key : {"device", "commit", "date", "dataset"}) EXPECT_FALSE(r.at(key).get<std::string>().empty()) << key;
        if (r.at("method") == "srbf") {
            EXPECT_TRUE(r.at("settings").is_object());
            for (const char* key : {"cpu_seconds", "seconds_finest", "peak_rss_mib", "model_bytes", "render_centre_rms", "render_texels_rms",
                                    "render_parameters_rms", "render_levels_texels_rms", "render_levels_parameters_rms",
                                    "render_one_frame_rms", "render_levels_one_frame_rms"})
                EXPECT_TRUE(finite_number(r.at(key))) << key;
            EXPECT_GT(r.at("holdout_pairs").get<int>(), 0);
            ASSERT_FALSE(r.at("levels").empty());
            for (const json& l : r.at("levels")) {
                EXPECT_TRUE(finite_number(l.at("rms")));
                EXPECT_TRUE(finite_number(l.at("holdout_rms")));
                EXPECT_TRUE(finite_number(l.at("seconds")));
            }
        }
        if (r.contains("model_rms")) {  // the CPU's evaluation of the written model agrees with the fitter's RMS
            EXPECT_NEAR(r.at("model_rms").get<double>(), r.at("rms").get<double>(), 1e-3 * r.at("data_rms").get<double>() + 1e-6);
        }
    }
    EXPECT_EQ(methods, (std::set<std::string>{"srbf", "svd", "pca-view", "interp"}));
    EXPECT_EQ(groups, (std::set<std::string>{"real", "variants", "scaling-texels", "stress"}));

    // results.csv and levels.csv: the header's columns on every line, one line per row / level.
    const auto csv = parse_csv(read_all(out / "results.csv"));
    ASSERT_EQ(csv.size(), rows.size() + 1);
    const std::vector<std::string> expected_start = {"matrix", "group", "dataset", "dataset_kind", "method", "variant", "lobes", "modes", "reparam"};
    ASSERT_GE(csv[0].size(), expected_start.size());
    EXPECT_EQ(std::vector<std::string>(csv[0].begin(), csv[0].begin() + std::ptrdiff_t(expected_start.size())), expected_start);
    for (const char* column : {"rms", "holdout_rms", "seconds", "model_bytes", "device", "commit", "date", "settings"})
        EXPECT_NE(std::find(csv[0].begin(), csv[0].end(), column), csv[0].end()) << column;
    const auto rms_column = std::size_t(std::find(csv[0].begin(), csv[0].end(), "rms") - csv[0].begin());
    for (std::size_t i = 1; i < csv.size(); ++i) {
        ASSERT_EQ(csv[i].size(), csv[0].size()) << "line " << i;
        EXPECT_TRUE(std::isfinite(std::stod(csv[i][rms_column]))) << "line " << i;
    }
    std::size_t levels = 0;
    for (const json& r : rows) levels += r.value("levels", json::array()).size();
    const auto level_csv = parse_csv(read_all(out / "levels.csv"));
    ASSERT_EQ(level_csv.size(), levels + 1);
    for (const auto& line : level_csv) EXPECT_EQ(line.size(), level_csv[0].size());

    // The report: generated, with every image it links present (a PNG), and one per section at least
    // where matplotlib is installed.
    const std::string md = read_all(out / "RESULTS.md");
    EXPECT_NE(md.find("# Benchmark results: matrix `smoke`"), std::string::npos);
    EXPECT_NE(md.find("## Headline figures"), std::string::npos);
    EXPECT_NE(md.find("SVD rank"), std::string::npos);
    const std::regex image(R"(!\[[^\]]*\]\(([^)]+)\))");
    std::size_t images = 0;
    for (auto it = std::sregex_iterator(md.begin(), md.end(), image); it != std::sregex_iterator(); ++it) {
        const fs::path png = out / (*it)[1].str();
        ASSERT_TRUE(fs::exists(png)) << png;
        EXPECT_EQ(read_all(png).substr(1, 3), "PNG") << png;
        ++images;
    }
    if (md.find("No plots: matplotlib") == std::string::npos) {
        EXPECT_GE(images, 3u);
    }

    // --resume: nothing left to run, the same rows.
    const test::CommandResult again = test::run_command(command + " --resume --no-report");
    ASSERT_EQ(again.exit_code, 0) << again.output;
    EXPECT_EQ(json::parse(read_all(out / "results.json")).at("rows").size(), rows.size());
}

TEST(BenchBaselines, ByteCountsAndRanks) {
    using namespace bench;
    EXPECT_EQ(svd_bytes(100, 50, 2), 4u * 2 * (100 + 1 + 150));
    EXPECT_EQ(svd_rank_for_bytes(100, 50, svd_bytes(100, 50, 3)), 3u);
    EXPECT_EQ(svd_rank_for_bytes(100, 50, svd_bytes(100, 50, 3) - 1), 2u);
    const std::vector<std::size_t> per_view = {10, 0, 20};
    EXPECT_EQ(pca_view_bytes(100, per_view, 2), 4u * (100 * 2 + 30 * 2 + 30) + 4u * (100 * 2 + 60 * 2 + 60));
    EXPECT_EQ(pca_view_rank_for_bytes(100, per_view, pca_view_bytes(100, per_view, 4)), 4u);
    EXPECT_EQ(pca_view_rank_for_bytes(100, per_view, pca_view_bytes(100, per_view, 4) - 1), 3u);
}

TEST(BenchBaselines, RecoverLowRankDataAndInterpolateNeighbours) {
    using namespace bench;
    // 12 texels x (4 views x 6 lights), value = a(texel) * b(sample, c) + d(texel) * e(sample, c): rank 2.
    LevelData d;
    const DirectionSet bonn = DirectionSet::bonn81();
    std::vector<uint32_t> view_of;
    for (uint32_t v = 0; v < 4; ++v)
        for (uint32_t l = 0; l < 6; ++l) {
            d.lights.push_back(bonn[l * 7]);
            d.views.push_back(bonn[v * 11]);
            view_of.push_back(v);
        }
    d.texels = 12;
    d.samples = d.lights.size();
    d.values.resize(d.texels * d.samples * 3);
    for (std::size_t t = 0; t < d.texels; ++t)
        for (std::size_t s = 0; s < d.samples; ++s)
            for (std::size_t c = 0; c < 3; ++c)
                d.values[(t * d.samples + s) * 3 + c] =
                    float((1.0 + 0.1 * double(t)) * std::cos(0.3 * double(s + c)) + std::sin(0.7 * double(t)) * (0.2 + 0.05 * double(s * c)));
    std::vector<uint32_t> training, holdout;
    for (uint32_t s = 0; s < d.samples; ++s) (s % 6 == 5 ? holdout : training).push_back(s);

    Baselines b(d, training, holdout, view_of);
    EXPECT_EQ(b.training_pairs(), 20u);
    EXPECT_EQ(b.training_pairs_per_view(), (std::vector<std::size_t>{5, 5, 5, 5}));
    EXPECT_LT(b.svd(2).rms, 1e-5 * b.data_rms());
    EXPECT_GT(b.svd(1).rms, 1e-3 * b.data_rms());
    EXPECT_LT(b.pca_view(2).rms, 1e-5 * b.data_rms());  // per view, the mean and two components are exact for rank 2
    EXPECT_GT(b.pca_view(1).rms, 1e-3 * b.data_rms());
    // The measured values reproduce themselves; the held-out pairs come from their neighbours.
    const BaselineResult interp = b.interp();
    EXPECT_EQ(interp.rms, 0.0);
    EXPECT_GT(interp.holdout_rms, 0.0);
    // An SVD of full rank on the training pairs interpolates the held-out pairs exactly as interp does.
    EXPECT_NEAR(b.svd(12).holdout_rms, interp.holdout_rms, 1e-5);

    // A held-out pair that coincides with a training pair takes all its weight.
    const std::vector<Vec3> lights = {bonn[0], bonn[5], bonn[0]}, views = {bonn[3], bonn[3], bonn[3]};
    const std::vector<uint32_t> train = {0, 1}, held = {2};
    const Neighbours n = nearest_training_pairs(lights, views, train, held, 2);
    ASSERT_EQ(n.k, 2u);
    EXPECT_EQ(n.index[0], 0u);
    EXPECT_NEAR(n.weight[0], 1.0, 1e-9);
    EXPECT_NEAR(n.weight[0] + n.weight[1], 1.0, 1e-12);
}

}  // namespace
}  // namespace btf
