// btf-ingest as a user runs it: a summary on success, reuse on the second run, clear errors and exit
// codes on bad input and bad options.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "image/image.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;
using test::TempDir;

std::string ingest() { return "'" + (test::cli_dir() / "btf-ingest").string() + "'"; }

TEST(IngestCommand, BuildsThenReusesTheStore) {
    TempDir dir;
    test::write_bonn_dataset(dir / "data", {{0, 0}, {30, 90}}, {{0, 0}, {15, 0}, {60, 300}}, 12, 7, PixelFormat::uint8,
                             test::test_pattern);
    const std::string command = ingest() + " '" + (dir / "data").string() + "' --cache '" + (dir / "cache").string() + "'";
    const auto first = test::run_command(command);
    ASSERT_EQ(first.exit_code, 0) << first.output;
    EXPECT_THAT(first.output, HasSubstr("12x7 texels, 6 images (2 lights x 3 views)"));
    EXPECT_THAT(first.output, HasSubstr("4 levels (12x7 to 1x1)"));
    EXPECT_THAT(first.output, HasSubstr("peak resident memory"));
    EXPECT_THAT(first.output, ::testing::Not(HasSubstr("reused")));
    const auto second = test::run_command(command);
    ASSERT_EQ(second.exit_code, 0) << second.output;
    EXPECT_THAT(second.output, HasSubstr("reused"));
}

TEST(IngestCommand, ErrorsAndUsage) {
    TempDir dir;
    const auto missing = test::run_command(ingest() + " '" + (dir / "nothing").string() + "'");
    EXPECT_EQ(missing.exit_code, 1);
    EXPECT_THAT(missing.output, HasSubstr("btf-ingest: error: "));
    EXPECT_THAT(missing.output, HasSubstr((dir / "nothing").string()));
    const auto no_args = test::run_command(ingest());
    EXPECT_EQ(no_args.exit_code, 2);
    EXPECT_THAT(no_args.output, HasSubstr("expected one DATASET"));
    const auto bad_precision = test::run_command(ingest() + " x --precision fp64");
    EXPECT_EQ(bad_precision.exit_code, 2);
    EXPECT_THAT(bad_precision.output, HasSubstr("--precision must be fp16 or fp32"));
    const auto help = test::run_command(ingest() + " --help");
    EXPECT_EQ(help.exit_code, 0);
    EXPECT_THAT(help.output, HasSubstr("--memory-mib"));
}

// --describe: what the dataset holds, over every image, and no store built. The reference numbers
// are counted here from the written files read one by one.
TEST(IngestCommand, DescribeSaysWhatTheDatasetHoldsAndBuildsNothing) {
    TempDir dir;
    // Values 0, 1/4 ... 1: a fifth of them at the format's maximum (clipped) and a fifth exactly 0.
    const auto pattern = [](uint32_t x, uint32_t y, uint32_t c, std::size_t sample) { return float((x + 2 * y + 3 * c + sample) % 5) / 4.0f; };
    const auto files = test::write_bonn_dataset(dir / "data", {{0, 0}, {30, 90}}, {{0, 0}, {15, 0}, {60, 300}}, 12, 7, PixelFormat::uint8, pattern);
    double min = 1, max = 0, sum = 0;
    std::size_t values = 0, ones = 0, zeros = 0;
    for (const fs::path& file : files) {
        for (const float v : read_image_rgb(file).pixels) {
            min = std::min<double>(min, v), max = std::max<double>(max, v), sum += v;
            ++values, ones += v == 1.0f, zeros += v == 0.0f;
        }
    }
    const std::string command = ingest() + " '" + (dir / "data").string() + "' --describe --cache '" + (dir / "cache").string() + "'";
    const auto text = test::run_command(command);
    ASSERT_EQ(text.exit_code, 0) << text.output;
    EXPECT_THAT(text.output, HasSubstr("bonn folder, 12x7 texels, 6 images (every pair of 2 lights x 3 views)"));
    EXPECT_THAT(text.output, HasSubstr("uint8, 3 channels"));
    EXPECT_THAT(text.output, HasSubstr("lights   2 directions, theta 0 to 30 degrees"));
    EXPECT_THAT(text.output, HasSubstr("views    3 directions, theta 0 to 60 degrees"));
    EXPECT_THAT(text.output, HasSubstr("of values at the format's maximum"));
    EXPECT_FALSE(fs::exists(dir / "cache")) << "nothing built";

    const auto as_json = test::run_command("{ " + command + " --json 2>/dev/null; }");  // the progress lines go to stderr
    ASSERT_EQ(as_json.exit_code, 0) << as_json.output;
    const nlohmann::json d = nlohmann::json::parse(as_json.output);
    EXPECT_EQ(d.at("images"), 6);
    EXPECT_EQ(d.at("grid"), true);
    EXPECT_EQ(d.at("pixel_type"), "uint8");
    EXPECT_EQ(d.at("decode"), "stored");
    EXPECT_DOUBLE_EQ(d.at("values").at("r").at("min").get<double>(), min);
    EXPECT_DOUBLE_EQ(d.at("values").at("b").at("max").get<double>(), max);
    const double mean = (d.at("values").at("r").at("mean").get<double>() + d.at("values").at("g").at("mean").get<double>() +
                         d.at("values").at("b").at("mean").get<double>()) / 3;
    EXPECT_NEAR(mean, sum / double(values), 1e-9);
    EXPECT_NEAR(d.at("saturated_fraction").get<double>(), double(ones) / double(values), 1e-12);
    EXPECT_NEAR(d.at("zero_fraction").get<double>(), double(zeros) / double(values), 1e-12);
    EXPECT_GT(ones, values / 10);

    const auto json_alone = test::run_command(ingest() + " '" + (dir / "data").string() + "' --json");
    EXPECT_EQ(json_alone.exit_code, 2);
    EXPECT_THAT(json_alone.output, HasSubstr("--json goes with --describe"));
}

// Ctrl-C during the build: exit 130 like btf-fit (it was 1), and no partial store left.
TEST(IngestCommand, CtrlCExits130AndLeavesNoPartialStore) {
    TempDir dir;
    test::write_file(dir / "views.txt", "0 0\n30 0\n30 90\n30 180\n30 270\n60 0\n60 90\n60 180\n60 270\n");
    const auto synth = test::run_command("'" + (test::cli_dir() / "btf-synth").string() + "' --size 64 --views '" +
                                         (dir / "views.txt").string() + "' -o '" + (dir / "data").string() + "'");
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
    const std::string cache = (dir / "cache").string();
    const auto interrupted = test::run_command(
        ingest() + " '" + (dir / "data").string() + "' --threads 1 --cache '" + cache + "' > '" + (dir / "log").string() +
        "' 2>&1 & pid=$!; i=0; while ! ls -a '" + cache + "' 2>/dev/null | grep -q partial && [ $i -lt 1200 ]; do sleep 0.01; "
        "i=$((i+1)); done; kill -INT $pid; wait $pid; echo \"exit=$?\"; cat '" + (dir / "log").string() + "'");
    EXPECT_THAT(interrupted.output, HasSubstr("exit=130")) << interrupted.output;
    EXPECT_THAT(interrupted.output, HasSubstr("btf-ingest: interrupted"));
    EXPECT_TRUE(!fs::exists(dir / "cache") || fs::is_empty(dir / "cache"));
}

}  // namespace
}  // namespace btf
