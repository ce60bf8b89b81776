// btf-fit as a user runs it: a model and a report on success, clear errors and exit codes otherwise.
#include <fstream>
#include <regex>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "base/error.h"
#include "model/model_file.h"
#include "test_support.h"

namespace btf {
namespace {
using ::testing::HasSubstr;

std::string fit_command() { return "'" + (test::cli_dir() / "btf-fit").string() + "'"; }

TEST(FitCommand, WritesAModelAndAReport) {
    test::TempDir dir;
    test::write_bonn_dataset(dir / "data", {{0, 0}, {30, 0}, {30, 120}, {45, 240}, {60, 60}}, {{0, 0}, {30, 180}, {60, 90}},
                             4, 4, PixelFormat::uint16, test::test_pattern);
    const std::string model = (dir / "m.btfm").string();
    const auto r = test::run_command(fit_command() + " '" + (dir / "data").string() + "' -o '" + model + "' --cache '" +
                                     (dir / "cache").string() + "' --lobes 3 --modes 2 --iterations 20 --holdout 0.2 --c-mip 2e-5");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_THAT(r.output, HasSubstr("J=3 K=2 optimal"));
    EXPECT_THAT(r.output, HasSubstr("level"));
    const ModelFile m = read_model(model);
    EXPECT_EQ(m.levels.size(), 3u);
    EXPECT_EQ(m.shape.lobes, 3u);
    std::ifstream in(model + ".report.json");
    const auto report = nlohmann::json::parse(in);
    ASSERT_EQ(report["levels"].size(), 3u);
    EXPECT_GT(report["levels"][2]["rms"].get<double>(), 0.0);
    EXPECT_GT(report["levels"][2]["holdout_rms"].get<double>(), 0.0);
    EXPECT_EQ(report["settings"]["c_mip"].get<double>(), 2e-5);  // parsed as a double, exactly
    EXPECT_EQ(report["settings"]["c_smooth"].get<double>(), 0.0);
    EXPECT_EQ(report["settings"]["holdout"].get<double>(), 0.2);
    EXPECT_FALSE(report["levels"][2]["convergence"].empty());
    // The viewer's filter, recorded in the model from the rendered error the report gives: parameters
    // only where it shows within 5% of texel filtering's error (and no worst block over 3x the median).
    const nlohmann::json& finest = report["rendered_error"][0];
    bool parameters_as_good = true;
    for (const char* kind : {"between_texels", "between_levels"}) {
        if (finest[kind].is_null()) continue;
        const nlohmann::json& p = finest[kind]["parameters"];
        parameters_as_good = parameters_as_good && p["rms"].get<double>() <= 1.05 * finest[kind]["texels"]["rms"].get<double>() &&
                             p["worst_block"].get<double>() <= 3 * p["median_block"].get<double>();
    }
    EXPECT_EQ(m.fit["viewer_filter"], parameters_as_good ? "parameters" : "texels");
    EXPECT_EQ(report["settings"]["viewer_filter"], m.fit["viewer_filter"]);
    // The report's images, and no checkpoint left behind by a finished fit.
    EXPECT_TRUE(std::filesystem::exists(model + ".report/convergence.svg"));
    ASSERT_FALSE(report["images"]["comparison"]["samples"].empty());
    const std::size_t s = report["images"]["comparison"]["samples"][0]["sample"].get<std::size_t>();
    for (const char* kind : {"measured", "model", "error"})
        for (const char* format : {".png", ".exr"})  // shown, and the float values
            EXPECT_TRUE(std::filesystem::exists(btf::cat(model, ".report/sample_", s, "_", kind, format))) << kind << format;
    EXPECT_FALSE(std::filesystem::exists(model + ".checkpoint"));

    // An unfinished fit's checkpoint is neither overwritten nor resumed with other settings.
    std::filesystem::create_directories(model + ".checkpoint");
    test::write_file(model + ".checkpoint/fit.json", R"({"version": 1, "fingerprint": {"c_mip": 0.5}})");
    const std::string again = fit_command() + " '" + (dir / "data").string() + "' -o '" + model + "' --cache '" +
                              (dir / "cache").string() + "' --lobes 3 --modes 2";
    const auto refused = test::run_command(again);
    EXPECT_EQ(refused.exit_code, 1);
    EXPECT_THAT(refused.output, HasSubstr("pass --resume"));
    const auto other = test::run_command(again + " --resume");
    EXPECT_EQ(other.exit_code, 1);
    EXPECT_THAT(other.output, HasSubstr("checkpoint of a different fit"));
    std::filesystem::remove_all(model + ".checkpoint");

    // Only the scene's directions: views within 40 degrees keep 2 of the 3 views.
    const auto scene = test::run_command(again + " --max-view-angle 40 --iterations 3 --subsample-iterations 2");
    ASSERT_EQ(scene.exit_code, 0) << scene.output;
    EXPECT_THAT(scene.output, HasSubstr("samples  10 of 15 within the scene's directions"));
    EXPECT_EQ(read_model(model).fit["training_samples"].get<int>(), 10);
    const auto one = test::run_command(again + " --max-light-angle 10 --max-view-angle 5 --iterations 2");
    EXPECT_EQ(one.exit_code, 0) << one.output;
    EXPECT_THAT(one.output, HasSubstr("samples  1 of 15"));
}

TEST(FitCommand, BadOptionsAreUsageErrors) {
    test::TempDir dir;
    const auto no_output = test::run_command(fit_command() + " somewhere");
    EXPECT_EQ(no_output.exit_code, 2);
    EXPECT_THAT(no_output.output, HasSubstr("no model file given"));
    const auto bad_lobes = test::run_command(fit_command() + " x -o y --lobes 65");
    EXPECT_EQ(bad_lobes.exit_code, 2);
    EXPECT_THAT(bad_lobes.output, HasSubstr("--lobes must be an integer in 1..64, got \"65\""));
    const auto bad_reparam = test::run_command(fit_command() + " x -o y --reparam half");
    EXPECT_EQ(bad_reparam.exit_code, 2);
    const auto bad_holdout = test::run_command(fit_command() + " x -o y --holdout 1");
    EXPECT_EQ(bad_holdout.exit_code, 2);
    EXPECT_THAT(bad_holdout.output, HasSubstr("--holdout must be a number in [0, 1), got \"1\""));
    const auto bad_fraction = test::run_command(fit_command() + " x -o y --subsample-fraction 0");
    EXPECT_EQ(bad_fraction.exit_code, 2);
    const auto bad_weight = test::run_command(fit_command() + " x -o y --c-mip 1e-5x");
    EXPECT_EQ(bad_weight.exit_code, 2);
    EXPECT_THAT(bad_weight.output, HasSubstr("--c-mip must be a number in [0, inf), got \"1e-5x\""));
    const auto bad_angle = test::run_command(fit_command() + " x -o y --max-light-angle 0");
    EXPECT_EQ(bad_angle.exit_code, 2);
    EXPECT_THAT(bad_angle.output, HasSubstr("--max-light-angle must be a number in (0, 90], got \"0\""));
    const auto missing = test::run_command(fit_command() + " '" + (dir / "none").string() + "' -o '" + (dir / "m").string() + "'");
    EXPECT_EQ(missing.exit_code, 1);
    EXPECT_THAT(missing.output, HasSubstr("no such file or folder"));
    const auto help = test::run_command(fit_command() + " --help");
    EXPECT_EQ(help.exit_code, 0);
    EXPECT_THAT(help.output, HasSubstr("--c-smooth"));
}

// Every command answers --version with its name, the project's version and the commit it was
// built from (alone or among other arguments), exit 0, and lists it in --help.
TEST(Commands, EveryCommandPrintsItsVersion) {
    const std::regex line(R"(btf-[a-z]+ [0-9]+\.[0-9]+\.[0-9]+ \(commit ([0-9a-f]{7,}(-dirty)?|unknown)\)\n)");
    for (const std::string name : {"btf-fit", "btf-ingest", "btf-synth", "btf-shard", "btf-devices", "btf-export"}) {
        const std::string command = "'" + (test::cli_dir() / name).string() + "'";
        const auto version = test::run_command(command + " --version");
        EXPECT_EQ(version.exit_code, 0) << name;
        EXPECT_TRUE(std::regex_match(version.output, line)) << version.output;
        EXPECT_TRUE(version.output.starts_with(name + " ")) << version.output;
        EXPECT_EQ(test::run_command(command + " --no-such-flag --version").output, version.output) << name;
        EXPECT_THAT(test::run_command(command + " --help").output, ::testing::HasSubstr("--version")) << name;
    }
}

}  // namespace
}  // namespace btf
