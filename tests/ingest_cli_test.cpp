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

}  // namespace
}  // namespace btf
