// The scene's directions as sample weights (btf-fit's and the server's max light / view angles).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "data/scene_weights.h"
#include "test_support.h"

namespace btf {
namespace {

TEST(SceneWeights, KeepOnlyTheSamplesWithinBothAngles) {
    const std::vector<Vec3> lights = {direction_from_angles({0, 0}), direction_from_angles({30, 0}), direction_from_angles({60, 0})};
    const std::vector<Vec3> views = {direction_from_angles({60, 90}), direction_from_angles({0, 0}), direction_from_angles({30, 0})};
    EXPECT_TRUE(scene_weights(lights, views, 90, 90).empty());  // every sample: FitOptions' "all 1"
    EXPECT_EQ(scene_weights(lights, views, 30, 90), (std::vector<float>{1, 1, 0}));  // 30 degrees is inside
    EXPECT_EQ(scene_weights(lights, views, 90, 40), (std::vector<float>{0, 1, 1}));
    EXPECT_EQ(scene_weights(lights, views, 45, 45), (std::vector<float>{0, 1, 0}));
    EXPECT_THAT(test::error_of([&] { scene_weights(lights, views, 10, 10); }), ::testing::HasSubstr("no sample has its light within 10"));
    EXPECT_THAT(test::error_of([&] { scene_weights(lights, views, 0, 90); }), ::testing::HasSubstr("must lie in (0, 90]"));
}

}  // namespace
}  // namespace btf
