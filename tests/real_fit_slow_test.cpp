// Fits of a real material (the decoded Bonn corduroy, box-filtered to 8x8, all 81 x 81 direction
// pairs): optimal reparameterization beats halfway, and K = 3 beats K = 1, at every level.
// Skipped, saying so, without the shared data.
#include <iostream>

#include <gtest/gtest.h>

#include "fitter.h"
#include "test_support.h"

namespace btf {
namespace {

TEST(RealFit, CorduroyOptimalBeatsHalfwayAndThreeModesBeatOne) {
    BTF_REQUIRE_SHARED_DATA("ubo2003-pca/corduroy");
    test::TempDir dir;
    const auto decode = test::run_command(test::python_with_numpy() + " '" +
                                          (test::shared_tools_dir() / "ubo2003_pca_decode.py").string() + "' '" +
                                          (test::shared_data_dir() / "ubo2003-pca" / "corduroy").string() +
                                          "' --size 8 --out '" + (dir / "cord8").string() + "'");
    ASSERT_EQ(decode.exit_code, 0) << decode.output;
    const LevelStore store = LevelStore::build(Dataset::open(dir / "cord8"), dir / "store", {});
    vk::Context ctx;
    auto fit = [&](ModelShape shape) {
        FitOptions o;
        o.shape = shape;
        o.iterations = 60;
        return fit_store(ctx, store, o);
    };
    const FitResult optimal = fit({8, 3, Reparam::optimal});
    const FitResult halfway = fit({8, 3, Reparam::halfway});
    const FitResult univariate = fit({8, 1, Reparam::optimal});
    for (std::size_t l = 0; l < optimal.levels.size(); ++l) {
        const double o = optimal.levels[l].rms, h = halfway.levels[l].rms, u = univariate.levels[l].rms;
        std::cout << "corduroy 8x8 level " << optimal.levels[l].level << ": optimal " << o << ", halfway " << h << " ("
                  << h / o << "x), K = 1 " << u << " (" << u / o << "x)\n";
        EXPECT_LT(o, h) << "level " << optimal.levels[l].level;
        EXPECT_LT(o, u) << "level " << optimal.levels[l].level;
    }
}

}  // namespace
}  // namespace btf
