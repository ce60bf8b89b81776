// Fits of the real materials (the decoded Bonn corduroy, impalla and wool, box-filtered to 8x8, all
// 81 x 81 direction pairs): optimal reparameterization keeps up with halfway (test_support.h), and
// K = 3 beats K = 1, at every level. Skipped, saying so, without the shared data.
#include <gtest/gtest.h>

#include "fit/fitter.h"
#include "test_support.h"

namespace btf {
namespace {

class RealFit : public ::testing::TestWithParam<std::string> {};

TEST_P(RealFit, OptimalKeepsUpWithHalfwayAndThreeModesBeatOne) {
    const std::string material = GetParam();
    BTF_REQUIRE_SHARED_DATA("ubo2003-pca/" + material);
    test::TempDir dir;
    const auto decode = test::run_command(test::python_with_numpy() + " '" +
                                          (test::shared_tools_dir() / "ubo2003_pca_decode.py").string() + "' '" +
                                          (test::shared_data_dir() / "ubo2003-pca" / material).string() +
                                          "' --size 8 --out '" + (dir / "data").string() + "'");
    ASSERT_EQ(decode.exit_code, 0) << decode.output;
    const LevelStore store = LevelStore::build(Dataset::open(dir / "data"), dir / "store", {});
    const vk::Context ctx;
    test::expect_optimal_keeps_up_with_halfway_and_beats_one_mode(ctx, store, material + " 8x8");
}

INSTANTIATE_TEST_SUITE_P(Bonn, RealFit, ::testing::Values("corduroy", "impalla", "wool"),
                         [](const auto& param_info) { return param_info.param; });

}  // namespace
}  // namespace btf
