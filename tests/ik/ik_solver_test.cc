#include "ik/ik_solver.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "ik/bvh.h"
#include "ik/ik_eval.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A committed clip, its HALPE-26 (or other) map and its synthetic keypoints.
struct Clip {
  Bvh bvh;
  KeypointMap map;
  std::vector<Eigen::Vector3d> keypoints;
  std::vector<double> weights;

  Clip(const std::string& bvh_file, const SyntheticKeypointOptions& synth = {},
       const std::string& map_file = "bandai_namco_halpe26.yaml")
      : bvh(ReadBvh(test::DataPath("bvh/" + bvh_file))),
        map(LoadKeypointMap(test::ShippedDataPath("keypoint_maps/" + map_file), bvh.skeleton)) {
    SynthesizeKeypoints(bvh.skeleton, bvh.motion, map, synth, &keypoints, &weights);
  }
  const Skeleton& skeleton() const { return bvh.skeleton; }
  int frames() const { return bvh.motion.num_frames; }
  size_t size() const { return map.bindings.size(); }
  Span<const Eigen::Vector3d> frame_keypoints(int f) const {
    return Span<const Eigen::Vector3d>(keypoints.data() + f * size(), size());
  }
  Span<const double> frame_weights(int f) const {
    return Span<const double>(weights.data() + f * size(), size());
  }
  // Mean joint error in metres of solved channels against frame f.
  double Mpjpe(const double* channels, int f, int root) const {
    return MeanJointError(skeleton(), channels, skeleton(), bvh.motion.frame(f), root) *
           map.skeleton_unit_m;
  }
};

IkOptions WeakPrior() {
  IkOptions options;
  options.prior_weight = 1e-4;  // noiseless input: the prior only adds lag
  return options;
}

// E|n| for isotropic Gaussian noise of std sigma per axis (Maxwell mean).
double MeanNoiseNorm(double sigma) { return sigma * std::sqrt(8.0 / kPi); }

TEST(IkSolver, FreeRootIsHipsAndUnmovedJointsStay) {
  const Clip clip("bow_active_30f.bvh");
  IkSolver solver(clip.skeleton(), clip.map);
  const Skeleton& s = clip.skeleton();
  EXPECT_EQ(s.name(solver.root_joint()), "Hips");
  std::vector<double> out(s.num_channels());
  ASSERT_EQ(solver.Solve(clip.frame_keypoints(0), clip.frame_weights(0), out).status,
            IkStatus::kOk);
  // joint_Root keeps its reference (zero) channels; hands (no finger points) keep theirs.
  const JointChannels& top = s.channels(s.Find("joint_Root"));
  for (int c = top.first; c < top.first + top.count; ++c) EXPECT_NEAR(out[c], 0.0, 1e-9);
  const JointChannels& hand = s.channels(s.Find("Hand_L"));
  for (int c : hand.rotation) EXPECT_NEAR(out[c], 0.0, 1e-9);
  EXPECT_EQ(solver.pose().rotation.size(), static_cast<size_t>(s.num_joints()));
}

TEST(IkSolver, NoiselessKeypointsRecoverJointPositions) {
  for (const char* file :
       {"walk_turn_left_90f.bvh", "bow_active_30f.bvh", "wave_left_original_20f.bvh"}) {
    const Clip clip(file);
    IkSolver solver(clip.skeleton(), clip.map, WeakPrior());
    std::vector<double> out(clip.skeleton().num_channels());
    WorldPose solved, truth;
    double sum = 0;
    for (int f = 0; f < clip.frames(); ++f) {
      const IkResult r = solver.Solve(clip.frame_keypoints(f), clip.frame_weights(f), out);
      ASSERT_EQ(r.status, IkStatus::kOk) << file << " frame " << f;
      EXPECT_EQ(r.initialised, f == 0);
      EXPECT_LT(r.rms_error_m, 2e-4) << file << " frame " << f;
      sum += clip.Mpjpe(out.data(), f, solver.root_joint());
      // Joints a keypoint sits on are pinned down to a fraction of a millimetre; the spine
      // and clavicle bases (no keypoint; a null space of HALPE-26) to millimetres.
      ForwardKinematics(clip.skeleton(), out.data(), &solved);
      ForwardKinematics(clip.skeleton(), clip.bvh.motion.frame(f), &truth);
      for (const KeypointBinding& b : clip.map.bindings) {
        if (!b.offset.isZero()) continue;
        const double error_m = (solved.position[b.joint] - truth.position[b.joint]).norm() * 0.01;
        EXPECT_LT(error_m, 5e-4) << file << " frame " << f << " " << clip.skeleton().name(b.joint);
      }
    }
    const double mpjpe = sum / clip.frames();
    EXPECT_LT(mpjpe, 1e-3) << file;
    RecordProperty(std::string("mpjpe_mm_") + file, std::to_string(mpjpe * 1e3));
  }
}

TEST(IkSolver, Coco17KeypointsAlsoTrack) {
  const Clip clip("bow_active_30f.bvh", {}, "bandai_namco_coco17.yaml");
  IkSolver solver(clip.skeleton(), clip.map, WeakPrior());
  std::vector<double> out(clip.skeleton().num_channels());
  double sum = 0;
  for (int f = 0; f < clip.frames(); ++f) {
    ASSERT_EQ(solver.Solve(clip.frame_keypoints(f), clip.frame_weights(f), out).status,
              IkStatus::kOk);
    sum += clip.Mpjpe(out.data(), f, solver.root_joint());
  }
  // No neck, mid-hip or feet points: the spine and the toes are less determined.
  EXPECT_LT(sum / clip.frames(), 0.01);
}

TEST(IkSolver, GaussianNoiseStaysBelowTheNoiseFloor) {
  // Bound: a keypoint's own error is E|n| = sigma * sqrt(8 / pi) (3.19 cm for 2 cm per axis).
  // The solve fits 26 noisy points with rigid bones and a prior toward the last frame, so it
  // averages the noise: the joints must come out no worse than 0.75 of that floor (measured
  // 0.56 and 0.69 on these clips with the default prior).
  const double sigma = 0.02;
  for (const char* file : {"walk_turn_left_90f.bvh", "bow_active_30f.bvh"}) {
    const Clip clip(file, {sigma, 0.0, 17});
    IkSolver solver(clip.skeleton(), clip.map);
    std::vector<double> out(clip.skeleton().num_channels());
    double sum = 0;
    for (int f = 0; f < clip.frames(); ++f) {
      const IkResult r = solver.Solve(clip.frame_keypoints(f), clip.frame_weights(f), out);
      ASSERT_EQ(r.status, IkStatus::kOk) << file << " frame " << f;
      sum += clip.Mpjpe(out.data(), f, solver.root_joint());
    }
    const double mpjpe = sum / clip.frames();
    EXPECT_LT(mpjpe, 0.75 * MeanNoiseNorm(sigma)) << file;
    EXPECT_GT(mpjpe, 0.2 * MeanNoiseNorm(sigma)) << file << ": suspiciously good";
    RecordProperty(std::string("mpjpe_mm_") + file, std::to_string(mpjpe * 1e3));
  }
}

TEST(IkSolver, ThirtyPercentMissingStillConverges) {
  const Clip clip("walk_turn_left_90f.bvh", {0.0, 0.3, 5});
  IkSolver solver(clip.skeleton(), clip.map, WeakPrior());
  std::vector<double> out(clip.skeleton().num_channels());
  double sum = 0;
  int missing = 0, tracked = 0;
  for (int f = 0; f < clip.frames(); ++f) {
    for (double w : clip.frame_weights(f)) missing += w == 0;
    const IkResult r = solver.Solve(clip.frame_keypoints(f), clip.frame_weights(f), out);
    // Until the torso is seen the solver may only fit part of the pose; then it keeps going.
    if (tracked == 0 && r.status == IkStatus::kPartial) continue;
    ASSERT_EQ(r.status, IkStatus::kOk) << "frame " << f;
    ++tracked;
    EXPECT_LT(r.keypoints_used, 26);
    EXPECT_LT(r.rms_error_m, 5e-4) << "frame " << f;  // it fits the points it has
    sum += clip.Mpjpe(out.data(), f, solver.root_joint());
  }
  EXPECT_NEAR(missing / (26.0 * clip.frames()), 0.3, 0.05);
  EXPECT_GT(tracked, clip.frames() - 5);
  // Joints whose keypoints are missing are held by the prior: centimetres at worst.
  EXPECT_LT(sum / tracked, 0.006);
  RecordProperty("mpjpe_mm", std::to_string(sum / tracked * 1e3));
}

// Rotates keypoints (and a ground-truth pose's joints) about an axis through `pivot`.
void Rotate(const Eigen::Matrix3d& R, const Eigen::Vector3d& pivot, Span<Eigen::Vector3d> points) {
  for (Eigen::Vector3d& p : points) p = R * (p - pivot) + pivot;
}

double WorldMpjpeM(const Clip& clip, const double* channels, int f, int root,
                   const Eigen::Matrix3d& R, const Eigen::Vector3d& pivot_m) {
  WorldPose solved, truth;
  ForwardKinematics(clip.skeleton(), channels, &solved);
  ForwardKinematics(clip.skeleton(), clip.bvh.motion.frame(f), &truth);
  double sum = 0;
  int n = 0;
  for (int j = 0; j < clip.skeleton().num_joints(); ++j) {
    if (clip.skeleton().is_end_site(j) || !clip.skeleton().IsAncestorOrSelf(root, j)) continue;
    const Eigen::Vector3d expected = R * (truth.position[j] * 0.01 - pivot_m) + pivot_m;
    sum += (solved.position[j] * 0.01 - expected).norm();
    ++n;
  }
  return sum / n;
}

TEST(IkSolver, FullTurnHasNoEulerJumps) {
  // The walk clip played forward then backward (180 frames), with the whole world turned
  // about the vertical by 2 degrees a frame: a full turn, across every +-180 wrap.
  const Clip clip("walk_turn_left_90f.bvh");
  IkSolver solver(clip.skeleton(), clip.map, WeakPrior());
  const int n = 2 * clip.frames();
  const std::vector<int> rotation_channels = clip.skeleton().RotationChannelIndices();
  std::vector<double> out(clip.skeleton().num_channels()), previous;
  std::vector<Eigen::Vector3d> keypoints(clip.size());
  const Eigen::Vector3d pivot = clip.frame_keypoints(0)[Halpe26().Find("mid_hip")];
  double worst_step = 0, sum = 0;
  for (int i = 0; i < n; ++i) {
    const int f = i < clip.frames() ? i : n - 1 - i;
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(2.0 * i * kPi / 180.0, Eigen::Vector3d::UnitY()).toRotationMatrix();
    const Span<const Eigen::Vector3d> source = clip.frame_keypoints(f);
    std::copy(source.begin(), source.end(), keypoints.begin());
    Rotate(R, pivot, keypoints);
    ASSERT_EQ(solver.Solve(keypoints, clip.frame_weights(f), out).status, IkStatus::kOk) << i;
    sum += WorldMpjpeM(clip, out.data(), f, solver.root_joint(), R, pivot);
    if (!previous.empty()) {
      for (int c : rotation_channels)
        worst_step = std::max(worst_step, std::abs(out[c] - previous[c]));
    }
    previous = out;
  }
  EXPECT_LT(worst_step, 90.0) << "an Euler channel jumped";
  EXPECT_LT(sum / n, 1.5e-3);
  RecordProperty("worst_step_deg", std::to_string(worst_step));
}

TEST(IkSolver, ReacquiresAfterResetFarAwayAndInAZUpWorld) {
  const Clip walk("walk_turn_left_90f.bvh");
  const Clip bow("bow_active_30f.bvh");
  IkSolver solver(walk.skeleton(), walk.map, WeakPrior());
  std::vector<double> out(walk.skeleton().num_channels());
  for (int f = 0; f < 10; ++f) solver.Solve(walk.frame_keypoints(f), walk.frame_weights(f), out);

  // Reset, then a bow frame 7 m away, turned by 135 degrees.
  solver.Reset();
  const Eigen::Matrix3d yaw =
      Eigen::AngleAxisd(0.75 * kPi, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d far(5.0, 0.0, -5.0);
  std::vector<Eigen::Vector3d> keypoints(bow.size());
  const int f = 12;
  const Span<const Eigen::Vector3d> source = bow.frame_keypoints(f);
  for (size_t k = 0; k < keypoints.size(); ++k) keypoints[k] = yaw * source[k] + far;
  IkResult r = solver.Solve(keypoints, bow.frame_weights(f), out);
  ASSERT_EQ(r.status, IkStatus::kOk);
  EXPECT_TRUE(r.initialised);
  WorldPose solved, truth;
  ForwardKinematics(bow.skeleton(), out.data(), &solved);
  ForwardKinematics(bow.skeleton(), bow.bvh.motion.frame(f), &truth);
  double sum = 0;
  int n = 0;
  for (int j = solver.root_joint(); j < bow.skeleton().num_joints(); ++j) {
    if (bow.skeleton().is_end_site(j)) continue;
    sum += (solved.position[j] * 0.01 - (yaw * truth.position[j] * 0.01 + far)).norm();
    ++n;
  }
  EXPECT_LT(sum / n, 2e-3);

  // Without a Reset, a jump back is tracked: Levenberg-Marquardt gets there from the warm
  // start, or (given too few iterations to) the large error triggers a re-initialisation.
  r = solver.Solve(bow.frame_keypoints(f), bow.frame_weights(f), out);
  EXPECT_EQ(r.status, IkStatus::kOk);
  EXPECT_LT(bow.Mpjpe(out.data(), f, solver.root_joint()), 2e-3);
  IkOptions hasty = WeakPrior();
  hasty.max_iterations = 1;
  IkSolver lost(walk.skeleton(), walk.map, hasty);
  ASSERT_EQ(lost.Solve(walk.frame_keypoints(0), walk.frame_weights(0), out).status, IkStatus::kOk);
  r = lost.Solve(keypoints, bow.frame_weights(f), out);
  EXPECT_EQ(r.status, IkStatus::kOk);
  EXPECT_TRUE(r.initialised);

  // A fresh solver on a Z-up world (everything turned by +90 degrees about X).
  IkSolver z_up(walk.skeleton(), walk.map, WeakPrior());
  const Eigen::Matrix3d to_z_up =
      Eigen::AngleAxisd(0.5 * kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
  sum = 0;
  for (int g = 0; g < walk.frames(); ++g) {
    const Span<const Eigen::Vector3d> src = walk.frame_keypoints(g);
    std::vector<Eigen::Vector3d> rotated(src.begin(), src.end());
    Rotate(to_z_up, Eigen::Vector3d::Zero(), rotated);
    ASSERT_EQ(z_up.Solve(rotated, walk.frame_weights(g), out).status, IkStatus::kOk) << g;
    sum += WorldMpjpeM(walk, out.data(), g, z_up.root_joint(), to_z_up, Eigen::Vector3d::Zero());
  }
  EXPECT_LT(sum / walk.frames(), 1e-3);
}

// Where the keypoints leave a bone's twist free (a thigh between the hip and knee points, a
// 3-DOF knee below), 2 cm of noise walks the twist away over a clip; the twist prior keeps
// it near the clip's own (the solve starts from its first frame). Joint j + 1 is j's child
// on these limbs (depth-first order).
TEST(IkSolver, TwistPriorKeepsFreeTwistsNearTheRestPose) {
  const Clip clip("walk_turn_left_90f.bvh", {0.02, 0.0, 23});
  auto mean_rotation_error = [&](double twist_weight) {
    IkOptions options;
    options.twist_prior_weight = twist_weight;
    IkSolver solver(clip.skeleton(), clip.map, options);
    solver.SetReferenceChannels(
        Span<const double>(clip.bvh.motion.frame(0), clip.skeleton().num_channels()));
    std::vector<double> out(clip.skeleton().num_channels());
    LocalPose solved, truth;
    double sum = 0;
    int n = 0;
    for (int f = 0; f < clip.frames(); ++f) {
      EXPECT_EQ(solver.Solve(clip.frame_keypoints(f), clip.frame_weights(f), out).status,
                IkStatus::kOk);
      LocalPoseFromChannels(clip.skeleton(), out.data(), &solved);
      LocalPoseFromChannels(clip.skeleton(), clip.bvh.motion.frame(f), &truth);
      for (const char* name : {"UpperLeg_L", "UpperLeg_R", "UpperArm_L", "UpperArm_R"}) {
        // The twist about the bone (toward its child) of truth^-1 * solved.
        const int j = clip.skeleton().Find(name);
        const Eigen::Vector3d axis = clip.skeleton().offset(j + 1).normalized();
        Eigen::Quaterniond d = truth.rotation[j].conjugate() * solved.rotation[j];
        if (d.w() < 0) d.coeffs() *= -1;
        sum += std::fabs(2 * std::atan2(d.vec().dot(axis), d.w())) * 180 / kPi;
        ++n;
      }
    }
    return sum / n;
  };
  const double free = mean_rotation_error(0.0), held = mean_rotation_error(1e-3);
  RecordProperty("free_deg", std::to_string(free));
  RecordProperty("held_deg", std::to_string(held));
  EXPECT_LT(held, 0.8 * free) << "twist prior " << held << " deg, without " << free << " deg";
}

TEST(IkSolver, InfeasibleInputReturnsAStatus) {
  const Clip clip("bow_active_30f.bvh");
  IkOptions no_partial;  // the partial fits have their own test
  no_partial.partial_min_keypoints = 0;
  IkSolver solver(clip.skeleton(), clip.map, no_partial);
  const size_t n = clip.size();
  std::vector<double> out(clip.skeleton().num_channels(), 123.0);
  std::vector<Eigen::Vector3d> nan(
      n, Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()));
  const std::vector<double> ones(n, 1.0), zeros(n, 0.0);

  // Before any pose: the reference channels come out.
  EXPECT_EQ(solver.Solve(nan, ones, out).status, IkStatus::kTooFewKeypoints);
  EXPECT_EQ(out[clip.skeleton().channels(1).rotation[0]], 0.0);

  // The torso is needed to initialise: everything but hips, shoulders, neck and mid-hip.
  std::vector<Eigen::Vector3d> kp(clip.frame_keypoints(0).begin(), clip.frame_keypoints(0).end());
  std::vector<double> w = ones;
  for (const char* name :
       {"left_hip", "right_hip", "mid_hip", "neck", "left_shoulder", "right_shoulder"})
    w[Halpe26().Find(name)] = 0.0;
  EXPECT_EQ(solver.Solve(kp, w, out).status, IkStatus::kTooFewKeypoints);

  const IkResult ok = solver.Solve(kp, ones, out);
  ASSERT_EQ(ok.status, IkStatus::kOk);
  const std::vector<double> good = out;

  // Now each bad frame holds the last output.
  auto expect_held = [&](IkStatus expected, const std::vector<Eigen::Vector3d>& points,
                         const std::vector<double>& weights) {
    std::fill(out.begin(), out.end(), -1.0);
    EXPECT_EQ(solver.Solve(points, weights, out).status, expected);
    EXPECT_EQ(out, good);
  };
  expect_held(IkStatus::kTooFewKeypoints, nan, ones);
  expect_held(IkStatus::kTooFewKeypoints, kp, zeros);
  std::vector<double> five = zeros;
  for (int k = 0; k < 5; ++k) five[k + 5] = 1.0;
  expect_held(IkStatus::kTooFewKeypoints, kp, five);
  std::vector<double> negative = ones;
  negative[3] = -1.0;
  expect_held(IkStatus::kInvalidInput, kp, negative);
  std::vector<double> nan_weight = ones;
  nan_weight[7] = std::numeric_limits<double>::quiet_NaN();
  expect_held(IkStatus::kInvalidInput, kp, nan_weight);
  std::vector<Eigen::Vector3d> inf_point = kp;
  inf_point[2] = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  EXPECT_EQ(solver.Solve(inf_point, ones, out).status, IkStatus::kOk);  // just one missing

  // And tracking goes on.
  EXPECT_EQ(solver.Solve(clip.frame_keypoints(1), clip.frame_weights(1), out).status,
            IkStatus::kOk);
  EXPECT_LT(clip.Mpjpe(out.data(), 1, solver.root_joint()), 0.01);

  // A fit worse than max_rms_error_m (here: any noisy one) is reported, and still written.
  const Clip noisy("bow_active_30f.bvh", {0.02, 0.0, 4});
  IkOptions strict;
  strict.max_rms_error_m = 1e-3;
  IkSolver picky(noisy.skeleton(), noisy.map, strict);
  std::fill(out.begin(), out.end(), -1.0);
  const IkResult bad = picky.Solve(noisy.frame_keypoints(0), noisy.frame_weights(0), out);
  EXPECT_EQ(bad.status, IkStatus::kNoConvergence);
  EXPECT_GT(bad.rms_error_m, 1e-3);
  EXPECT_LT(noisy.Mpjpe(out.data(), 0, picky.root_joint()), 0.05);

  // Wrong buffer sizes are a programmer error.
  std::vector<double> short_out(3);
  EXPECT_THROW(solver.Solve(kp, ones, short_out), CheckError);
}

// The limb keypoints a performer walking in from the right shows first, in that order: the
// right arm and leg, then the left arm. No torso to fit until the left hip shows.
const char* const kEnteringOrder[] = {"right_wrist",   "right_elbow", "right_shoulder",
                                      "right_hip",     "right_knee",  "right_ankle",
                                      "left_shoulder", "left_elbow",  "left_wrist"};

// Frame f < 15 of an entering performer keeps 2 + 7 f / 14 of those (2 to 9) and nothing else.
int EnteringShown(int f) { return 2 + 7 * f / 14; }
std::vector<double> EnteringWeights(Span<const double> weights, int f) {
  std::vector<double> out(weights.begin(), weights.end());
  if (f >= 15) return out;
  std::fill(out.begin(), out.end(), 0.0);
  for (int i = 0; i < EnteringShown(f); ++i) {
    const int k = Halpe26().Find(kEnteringOrder[i]);
    out[k] = weights[k];
  }
  return out;
}

int JointIndex(const Skeleton& s, const std::string& name) {
  for (int j = 0; j < s.num_joints(); ++j)
    if (s.name(j) == name) return j;
  ADD_FAILURE() << "no joint " << name;
  return 0;
}

TEST(IkSolver, PerformerEnteringGetsAPartialPoseWithLowConfidenceWhereUnconstrained) {
  const Clip clip("walk_turn_left_90f.bvh", {0.005, 0.0, 3});
  const Skeleton& s = clip.skeleton();
  IkSolver solver(s, clip.map);
  // Its rest pose is another frame of the clip, 60 degrees of turn away.
  solver.SetReferenceChannels(Span<const double>(clip.bvh.motion.frame(60), s.num_channels()));
  std::vector<double> out(s.num_channels());
  WorldPose world;
  std::vector<Eigen::Vector3d> fitted;
  const int hips = JointIndex(s, "Hips"), lower_arm_r = JointIndex(s, "LowerArm_R"),
            upper_leg_l = JointIndex(s, "UpperLeg_L"), lower_leg_l = JointIndex(s, "LowerLeg_L"),
            neck = JointIndex(s, "Neck");
  double worst_mm = 0;
  for (int f = 0; f < 20; ++f) {
    const std::vector<double> w = EnteringWeights(clip.frame_weights(f), f);
    const IkResult r = solver.Solve(clip.frame_keypoints(f), w, out);
    const std::vector<double>& confidence = solver.joint_confidence();
    if (f >= 15) {  // the whole body: initialised on the first such frame, then tracked
      ASSERT_EQ(r.status, IkStatus::kOk) << f;
      EXPECT_EQ(r.initialised, f == 15) << f;
      for (int j : {hips, lower_arm_r, upper_leg_l, lower_leg_l, neck})
        EXPECT_EQ(confidence[j], 1.0) << f << " " << s.name(j);
      continue;
    }
    ASSERT_EQ(r.status, IkStatus::kPartial) << f;
    // From the reference pose on the first frame, its root moved onto the keypoints; turned
    // too on the first with three torso points (both shoulders and the right hip); else
    // from the frame before.
    EXPECT_EQ(r.initialised, f == 0 || (EnteringShown(f) == 7 && EnteringShown(f - 1) == 6)) << f;
    EXPECT_EQ(r.keypoints_used, EnteringShown(f));
    // It fits what it was given.
    ForwardKinematics(s, out.data(), &world);
    KeypointsFromPose(clip.map, world, &fitted);
    for (size_t k = 0; k < w.size(); ++k) {
      if (w[k] <= 0) continue;
      const double d_mm = 1000 * (fitted[k] - clip.frame_keypoints(f)[k]).norm();
      worst_mm = std::max(worst_mm, d_mm);
      EXPECT_LT(d_mm, 20.0) << "frame " << f << " keypoint " << Halpe26().keypoints[k];
    }
    // The right forearm is seen (wrist and elbow); the left leg, the neck and the root's
    // orientation are not.
    EXPECT_EQ(confidence[lower_arm_r], 1.0) << f;
    for (int j : {hips, upper_leg_l, lower_leg_l, neck})
      EXPECT_EQ(confidence[j], kUnconstrainedJointConfidence) << f << " " << s.name(j);
  }
  RecordProperty("worst_fitted_mm", std::to_string(worst_mm));

  // Tracking, then a frame with only the right arm: the unseen joints hold their last pose.
  const LocalPose before = solver.pose();
  std::vector<double> arm(clip.size(), 0.0);
  for (const char* name : {"right_wrist", "right_elbow", "right_shoulder"})
    arm[Halpe26().Find(name)] = 1.0;
  const IkResult r = solver.Solve(clip.frame_keypoints(20), arm, out);
  ASSERT_EQ(r.status, IkStatus::kPartial);
  EXPECT_FALSE(r.initialised);
  for (int j : {upper_leg_l, lower_leg_l, neck}) {
    EXPECT_LT(solver.pose().rotation[j].angularDistance(before.rotation[j]), 1e-6) << s.name(j);
    EXPECT_EQ(solver.joint_confidence()[j], kUnconstrainedJointConfidence);
  }
  // One keypoint is not enough for anything: the last output is held, and nothing is trusted.
  std::vector<double> one(clip.size(), 0.0);
  one[Halpe26().Find("right_wrist")] = 1.0;
  const std::vector<double> held = out;
  EXPECT_EQ(solver.Solve(clip.frame_keypoints(21), one, out).status, IkStatus::kTooFewKeypoints);
  EXPECT_EQ(out, held);
  EXPECT_EQ(solver.joint_confidence()[lower_arm_r], 0.0);
}

TEST(IkSolver, ALegTriangulatedOntoSomeoneElseCostsTheLegNotTheFrame) {
  // Frames 40-49: the left leg from the knee down sits 0.8 m to the side, as when two of four
  // views put it on another performer. RMS over the 26 keypoints is then about 0.35 m.
  const Clip clip("walk_turn_left_90f.bvh", {0.005, 0.0, 3});
  const Skeleton& s = clip.skeleton();
  std::vector<int> leg;
  for (const char* name :
       {"left_knee", "left_ankle", "left_heel", "left_big_toe", "left_small_toe"})
    leg.push_back(Halpe26().Find(name));
  auto keypoints = [&](int f) {
    std::vector<Eigen::Vector3d> kp(clip.frame_keypoints(f).begin(), clip.frame_keypoints(f).end());
    if (f >= 40 && f < 50)
      for (int k : leg) kp[k] += Eigen::Vector3d(0.8, 0, 0);
    return kp;
  };
  const int upper_leg_l = JointIndex(s, "UpperLeg_L"), upper_leg_r = JointIndex(s, "UpperLeg_R"),
            upper_arm_l = JointIndex(s, "UpperArm_L");

  IkOptions off;
  off.outlier_m = 0;
  IkSolver strict(s, clip.map, off), solver(s, clip.map);
  std::vector<double> out(s.num_channels()), strict_out(s.num_channels());
  WorldPose solved, truth;
  for (int f = 0; f < 60; ++f) {
    const std::vector<Eigen::Vector3d> kp = keypoints(f);
    const bool bad = f >= 40 && f < 50;
    const IkResult without = strict.Solve(kp, clip.frame_weights(f), strict_out);
    EXPECT_EQ(without.status, bad ? IkStatus::kNoConvergence : IkStatus::kOk) << f;

    const IkResult r = solver.Solve(kp, clip.frame_weights(f), out);
    ASSERT_EQ(r.status, IkStatus::kOk) << f;
    EXPECT_EQ(r.initialised, f == 0) << f;  // tracking never breaks
    // The leg's far keypoints go. Those the rest of the leg pulled toward the wrong place may
    // stay when they end within outlier_m of the solve without the rest (the tracked leg
    // drifts toward the wrong one over the ten frames: 5 dropped on the first, 3 on the last).
    if (bad) {
      EXPECT_GE(r.outliers, 3) << f;
      EXPECT_LE(r.outliers, 5) << f;
    } else {
      EXPECT_EQ(r.outliers, 0) << f;
    }
    EXPECT_EQ(r.keypoints_used, 26 - r.outliers) << f;
    EXPECT_LT(r.rms_error_m, bad ? 0.05 : 0.01) << f;
    const std::vector<double>& confidence = solver.joint_confidence();
    EXPECT_EQ(confidence[upper_leg_l], bad ? kUnconstrainedJointConfidence : 1.0) << f;
    EXPECT_EQ(confidence[upper_leg_r], 1.0) << f;
    // Everything but the left leg is where it should be.
    ForwardKinematics(s, out.data(), &solved);
    ForwardKinematics(s, clip.bvh.motion.frame(f), &truth);
    for (int j : {upper_leg_r, upper_arm_l, JointIndex(s, "Head"), JointIndex(s, "Hand_R")}) {
      EXPECT_LT((solved.position[j] - truth.position[j]).norm() * clip.map.skeleton_unit_m, 0.02)
          << f << " " << s.name(j);
    }
  }
}

TEST(IkSolver, CalibrationRecoversBoneScales) {
  // The subject: the dataset's skeleton 10% larger, with 30% longer clavicles on top.
  const Clip clip("walk_turn_left_90f.bvh");
  const Skeleton& s = clip.skeleton();
  std::vector<Eigen::Vector3d> offsets(s.num_joints());
  for (int j = 0; j < s.num_joints(); ++j) {
    const bool clavicle = s.name(j) == "UpperArm_L" || s.name(j) == "UpperArm_R";
    offsets[j] = s.offset(j) * (clavicle ? 1.1 * 1.3 : 1.1);
  }
  const Skeleton subject = s.WithOffsets(offsets);
  Motion motion = clip.bvh.motion;
  const JointChannels& hips = s.channels(s.Find("Hips"));
  for (int f = 0; f < motion.num_frames; ++f) {
    for (int c : hips.position) motion.frame(f)[c] *= 1.1;
  }
  std::vector<Eigen::Vector3d> keypoints;
  std::vector<double> weights;
  SynthesizeKeypoints(subject, motion, clip.map, {0.005, 0.0, 3}, &keypoints, &weights);

  auto track_error = [&](IkSolver& solver, const Skeleton& model) {
    std::vector<double> out(s.num_channels());
    double sum = 0;
    for (int f = 0; f < motion.num_frames; ++f) {
      const size_t n = clip.size();
      solver.Solve(Span<const Eigen::Vector3d>(keypoints.data() + f * n, n),
                   Span<const double>(weights.data() + f * n, n), out);
      sum +=
          MeanJointError(model, out.data(), subject, motion.frame(f), solver.root_joint()) * 0.01;
    }
    return sum / motion.num_frames;
  };
  IkSolver plain(s, clip.map);
  const double plain_error = track_error(plain, s);

  IkSolver solver(s, clip.map);
  BoneScaleOptions options;
  options.max_frames = 30;
  const BoneScaleResult result = solver.CalibrateBoneScales(keypoints, weights, options);
  ASSERT_EQ(result.status, IkStatus::kOk);
  EXPECT_EQ(result.frames_used, 30);
  EXPECT_LT(result.rms_error_m, 0.008);  // the noise: sqrt(3) * 5 mm = 8.7 mm, less the fit
  auto scale = [&](const char* joint) { return result.bone_scale[s.Find(joint)]; };
  // Limb bones (their ends carry keypoints) within 3%; left and right share a scale.
  for (const char* bone : {"LowerArm_L", "Hand_L", "LowerLeg_L", "Foot_L", "UpperLeg_L"}) {
    EXPECT_NEAR(scale(bone), 1.1, 0.033) << bone;
  }
  EXPECT_EQ(scale("LowerArm_L"), scale("LowerArm_R"));
  // Shoulder width (UpperArm_L to UpperArm_R in the Chest's frame, reference pose) within 5%.
  auto shoulder_width = [&](const Skeleton& sk) {
    const Eigen::Vector3d l = sk.offset(sk.Find("Shoulder_L")) + sk.offset(sk.Find("UpperArm_L"));
    const Eigen::Vector3d r = sk.offset(sk.Find("Shoulder_R")) + sk.offset(sk.Find("UpperArm_R"));
    return (l - r).norm();
  };
  const Skeleton scaled = solver.ScaledSkeleton();
  EXPECT_NEAR(shoulder_width(scaled) / shoulder_width(subject), 1.0, 0.05);
  // Tracking with the fitted skeleton beats the unfitted one by far.
  const double fitted_error = track_error(solver, scaled);
  EXPECT_LT(fitted_error, 0.3 * plain_error);  // measured 6.3 vs 35.4 mm
  RecordProperty("plain_mpjpe_mm", std::to_string(plain_error * 1e3));
  RecordProperty("fitted_mpjpe_mm", std::to_string(fitted_error * 1e3));
}

// The message of the InputError that `options.Check()` throws ("" when it throws none).
std::string CheckMessage(const IkOptions& options) {
  try {
    options.Check();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(IkOptions, CheckNamesTheField) {
  IkOptions options;
  options.robust_scale_m = 0;
  EXPECT_NE(CheckMessage(options).find("robust_scale_m"), std::string::npos);
  options = {};
  options.min_keypoints = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.outlier_m = -0.1;
  EXPECT_NE(CheckMessage(options).find("outlier_m"), std::string::npos);
  options = {};
  options.partial_min_keypoints = options.min_keypoints + 1;
  EXPECT_NE(CheckMessage(options).find("partial_min_keypoints"), std::string::npos);
  BoneScaleOptions calibration;
  calibration.min_scale = 1.5;
  EXPECT_THROW(calibration.Check(), InputError);
  EXPECT_NO_THROW(IkOptions{}.Check());
}

}  // namespace
}  // namespace mocap
