// btf-ingest as a user runs it: a summary on success, reuse on the second run, clear errors and exit
// codes on bad input and bad options.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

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
