// Ctrl-C as a user presses it: btf-fit interrupted by SIGINT in the middle of its finest level exits
// 130 with the resume hint and keeps its checkpoint; the same command with --resume finishes and
// writes exactly the model of an uninterrupted run.
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "model/model_file.h"
#include "test_support.h"

namespace btf {
namespace {
namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

TEST(FitInterrupt, CtrlCKeepsTheCheckpointAndResumeEndsWithTheSameModel) {
    test::TempDir dir;
    {
        std::ofstream views(dir / "views.txt");
        views << "0 0\n30 0\n30 90\n30 180\n30 270\n60 0\n60 90\n60 180\n60 270\n";
    }
    const auto synth = test::run_command(quoted(test::cli_dir() / "btf-synth") + " --size 16 --views " +
                                         quoted(dir / "views.txt") + " -o " + quoted(dir / "data"));
    ASSERT_EQ(synth.exit_code, 0) << synth.output;
    // 16 tiles of 4x4 at level 0, each a fraction of a second: time to interrupt after the first.
    auto fit = [&](const fs::path& model) {
        return quoted(test::cli_dir() / "btf-fit") + " " + quoted(dir / "data") + " -o " + quoted(model) + " --cache " +
               quoted(dir / "cache") + " --tile 4 --lobes 12 --iterations 400 --subsample-iterations 0";
    };
    const fs::path model = dir / "m.btfm", checkpoint = dir / "m.btfm.checkpoint";
    const auto interrupted = test::run_command(
        fit(model) + " > " + quoted(dir / "log") + " 2>&1 & pid=$!; i=0; while [ ! -s " + quoted(checkpoint / "level_0.tiles") +
        " ] && [ $i -lt 1200 ]; do sleep 0.05; i=$((i+1)); done; kill -INT $pid; wait $pid; echo \"exit=$?\"; cat " +
        quoted(dir / "log"));
    EXPECT_THAT(interrupted.output, HasSubstr("exit=130")) << interrupted.output;
    EXPECT_THAT(interrupted.output, HasSubstr("with --resume to continue"));
    EXPECT_FALSE(fs::exists(model));
    ASSERT_TRUE(fs::exists(checkpoint / "level_0.tiles"));

    const auto resumed = test::run_command(fit(model) + " --resume");
    ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
    EXPECT_THAT(resumed.output, HasSubstr("resumed"));
    EXPECT_FALSE(fs::exists(checkpoint));  // a finished fit leaves none

    const fs::path reference = dir / "reference.btfm";
    const auto whole = test::run_command(fit(reference));
    ASSERT_EQ(whole.exit_code, 0) << whole.output;
    const ModelFile a = read_model(model), b = read_model(reference);
    ASSERT_EQ(a.levels.size(), b.levels.size());
    for (std::size_t l = 0; l < a.levels.size(); ++l) {
        EXPECT_EQ(a.levels[l].planes, b.levels[l].planes) << "level " << l;
        EXPECT_EQ(a.levels[l].rms, b.levels[l].rms) << "level " << l;
    }
}

}  // namespace
}  // namespace btf
