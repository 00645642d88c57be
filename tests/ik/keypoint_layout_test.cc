#include "ik/keypoint_layout.h"

#include <gtest/gtest.h>

#include <set>

namespace mocap {
namespace {

TEST(KeypointLayout, SizesAndKnownPositions) {
  EXPECT_EQ(Coco17().size(), 17);
  EXPECT_EQ(Halpe26().size(), 26);
  EXPECT_EQ(Body25().size(), 25);
  EXPECT_EQ(Coco17().Find("left_shoulder"), 5);
  EXPECT_EQ(Halpe26().Find("neck"), 18);
  EXPECT_EQ(Halpe26().Find("right_heel"), 25);
  EXPECT_EQ(Body25().Find("mid_hip"), 8);
  EXPECT_EQ(Body25().Find("right_small_toe"), 23);
  EXPECT_EQ(Body25().Find("left_ear"), 18);
  // HALPE-26 starts with COCO-17.
  for (int i = 0; i < 17; ++i) EXPECT_EQ(Halpe26().keypoints[i], Coco17().keypoints[i]);
}

TEST(KeypointLayout, LeftRightPairsMirror) {
  for (const KeypointLayout* layout : {&Coco17(), &Halpe26(), &Body25()}) {
    std::set<std::string> names(layout->keypoints.begin(), layout->keypoints.end());
    EXPECT_EQ(names.size(), layout->keypoints.size()) << layout->name << " has duplicate names";
    int lefts = 0;
    for (const std::string& k : layout->keypoints) lefts += k.rfind("left_", 0) == 0;
    EXPECT_EQ(static_cast<int>(layout->left_right.size()), lefts) << layout->name;
    for (int i = 0; i < layout->size(); ++i) EXPECT_EQ(layout->Mirror(layout->Mirror(i)), i);
  }
  EXPECT_EQ(Coco17().Mirror(Coco17().Find("left_wrist")), Coco17().Find("right_wrist"));
  EXPECT_EQ(Coco17().Mirror(0), 0);
  EXPECT_EQ(Halpe26().left_right.size(), 11u);
}

TEST(KeypointLayout, FindByName) {
  EXPECT_EQ(FindKeypointLayout("HALPE_26"), &Halpe26());
  EXPECT_EQ(FindKeypointLayout("halpe26"), &Halpe26());
  EXPECT_EQ(FindKeypointLayout("body-25"), &Body25());
  EXPECT_EQ(FindKeypointLayout("coco"), nullptr);
}

}  // namespace
}  // namespace mocap
