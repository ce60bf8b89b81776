// btf-shard as a cluster's workers run it: plan, every shard of every level (in any order, one of
// them twice after it died), merge, finish — and the model is btf-fit's, byte for byte. Steps taken
// out of order are refused with a message that says what to do.
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string tool(const char* name) { return "'" + (test::cli_dir() / name).string() + "'"; }
std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

TEST(ShardCommand, PlanRunMergeFinishEqualsBtfFit) {
    test::TempDir dir;
    test::write_bonn_dataset(dir / "data", {{0, 0}, {30, 0}, {30, 120}, {45, 240}, {60, 60}}, {{0, 0}, {30, 180}, {60, 90}}, 16, 16,
                             PixelFormat::uint16, test::test_pattern);
    const std::string options = " --lobes 3 --modes 2 --iterations 10 --subsample-iterations 5 --c-mip 2e-5 --tile 4";
    const std::string shard = tool("btf-shard"), work = " --work " + quoted(dir / "work");

    const auto plan = test::run_command(shard + " plan " + quoted(dir / "data") + work + " --shards 3" + options);
    ASSERT_EQ(plan.exit_code, 0) << plan.output;
    std::ifstream in(dir / "work" / "plan.json");
    const nlohmann::json planned = nlohmann::json::parse(in);
    ASSERT_EQ(planned.at("levels").size(), 5u);  // 1x1 first
    EXPECT_EQ(planned["levels"][0]["level"], 4);
    EXPECT_EQ(planned["levels"][4]["tiles"], 16);
    EXPECT_EQ(planned["levels"][4]["shards"], 3);
    EXPECT_EQ(planned["levels"][3]["shards"], 3);  // 4 tiles
    EXPECT_EQ(planned["levels"][0]["shards"], 1);
    const auto again = test::run_command(shard + " plan " + quoted(dir / "data") + work + " --shards 3" + options);
    EXPECT_EQ(again.exit_code, 1);
    EXPECT_THAT(again.output, HasSubstr("holds a fit already"));

    // Out of order: a level before the coarser one is merged; a merge before its shards ran.
    const auto early = test::run_command(shard + " run" + work + " --level 0 --shard 0");
    EXPECT_EQ(early.exit_code, 1);
    EXPECT_THAT(early.output, HasSubstr("merge its shards before fitting level 0"));
    const auto unmerged = test::run_command(shard + " merge" + work + " --level 4");
    EXPECT_EQ(unmerged.exit_code, 1);
    EXPECT_THAT(unmerged.output, HasSubstr("is not finished: shard 0"));
    const auto no_index = test::run_command("env -u SLURM_ARRAY_TASK_ID -u JOB_COMPLETION_INDEX " + shard + " run" + work + " --level 4");
    EXPECT_EQ(no_index.exit_code, 2);
    EXPECT_THAT(no_index.output, HasSubstr("which shard?"));
    const auto bad_index = test::run_command(shard + " run" + work + " --level 4 --shard 1");
    EXPECT_EQ(bad_index.exit_code, 2);
    EXPECT_THAT(bad_index.output, HasSubstr("shards 0..0"));
    const auto no_level = test::run_command(shard + " run" + work + " --level 9 --shard 0");
    EXPECT_EQ(no_level.exit_code, 1);
    EXPECT_THAT(no_level.output, HasSubstr("level 9 is not part of this fit"));
    const auto unfinished = test::run_command(shard + " finish" + work + " -o " + quoted(dir / "early.btfm"));
    EXPECT_EQ(unfinished.exit_code, 1);
    EXPECT_THAT(unfinished.output, HasSubstr("is not merged yet"));

    for (const auto& level : planned.at("levels")) {
        const int l = level.at("level"), shards = level.at("shards");
        for (int k = shards - 1; k >= 0; --k) {  // any order; the index as a Slurm array task gets it
            const auto r = test::run_command("SLURM_ARRAY_TASK_ID=" + std::to_string(k) + " " + shard + " run" + work + " --level " +
                                             std::to_string(l));
            ASSERT_EQ(r.exit_code, 0) << r.output;
        }
        if (l == 0) {  // a shard run twice (as after a requeue) finds its tiles done
            const auto rerun = test::run_command(shard + " run" + work + " --level 0 --shard 1");
            ASSERT_EQ(rerun.exit_code, 0) << rerun.output;
            EXPECT_THAT(rerun.output, HasSubstr("tiles read back"));
        }
        const auto merged = test::run_command(shard + " merge" + work + " --level " + std::to_string(l));
        ASSERT_EQ(merged.exit_code, 0) << merged.output;
    }
    const auto status = test::run_command(shard + " status" + work + " --json");
    ASSERT_EQ(status.exit_code, 0) << status.output;
    EXPECT_THAT(status.output, HasSubstr("\"finished\":true"));
    const auto finish = test::run_command(shard + " finish" + work + " -o " + quoted(dir / "sharded.btfm"));
    ASSERT_EQ(finish.exit_code, 0) << finish.output;

    const auto fit = test::run_command(tool("btf-fit") + " " + quoted(dir / "data") + " -o " + quoted(dir / "single.btfm") +
                                       " --cache " + quoted(dir / "cache") + options);
    ASSERT_EQ(fit.exit_code, 0) << fit.output;
    std::ifstream a(dir / "sharded.btfm", std::ios::binary), b(dir / "single.btfm", std::ios::binary);
    const std::string sharded((std::istreambuf_iterator<char>(a)), {}), single((std::istreambuf_iterator<char>(b)), {});
    EXPECT_FALSE(single.empty());
    EXPECT_TRUE(sharded == single) << "the sharded fit's model differs from btf-fit's";
}

}  // namespace
}  // namespace btf
