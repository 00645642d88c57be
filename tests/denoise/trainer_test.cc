#include "denoise/trainer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "denoise/channel_layout.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

TEST(DenoiseLoss, MatchesAHandComputedExample) {
  // One window of 4 frames, 1 feature: prediction 1 2 4 8, target 0 0 0 0, so d = 1 2 4 8.
  const float prediction[4] = {1, 2, 4, 8}, target[4] = {0, 0, 0, 0};
  // mean d^2 = (1 + 4 + 16 + 64) / 4 = 21.25
  // d' = (1, 2, 4) / dt, dt = 0.5: (2, 4, 8) -> mean square 84 / 3 = 28
  // d'' = (1, 2) / dt^2 = (4, 8) -> mean square 40
  const LossConfig loss = LossConfig::Weights(0.5, 0.25, 2.0);  // dt = 0.5 s
  EXPECT_NEAR(DenoiseLoss(loss, prediction, target, 1, 4, 1),
              (21.25 + 0.5 * 28.0 + 0.25 * 40.0) / 3.0, 1e-9);
  EXPECT_NEAR(DenoiseLoss(LossConfig::Mse(2.0), prediction, target, 1, 4, 1), 21.25 / 3.0, 1e-9);
  // The paper's weights make each term commensurate: a constant offset has no derivative
  // error, a ramp error of 1 degree per frame costs alpha * 30^2 = 1 in the first term.
  const LossConfig paper = LossConfig::Deriv(30.0);
  const float constant[4] = {2, 2, 2, 2}, ramp[4] = {0, 1, 2, 3};
  EXPECT_NEAR(DenoiseLoss(paper, constant, target, 1, 4, 1), 4.0 / 3.0, 1e-6);
  EXPECT_NEAR(DenoiseLoss(paper, ramp, target, 1, 4, 1), (14.0 / 4.0 + 1.0 + 0.0) / 3.0, 1e-6);
  // Means over batch and features.
  const float p2[8] = {1, 2, 4, 8, 1, 2, 4, 8}, t2[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_NEAR(DenoiseLoss(loss, p2, t2, 2, 4, 1), DenoiseLoss(loss, prediction, target, 1, 4, 1),
              1e-9);
}

// Feature weights multiply each feature's squared errors, derivative terms included.
TEST(DenoiseLoss, FeatureWeightsScaleEachFeaturesTerms) {
  // 1 window, 3 frames, 2 features: feature 0 errs 1 2 4, feature 1 errs 0 0 0.
  const float prediction[6] = {1, 0, 2, 0, 4, 0}, target[6] = {0, 0, 0, 0, 0, 0};
  LossConfig loss = LossConfig::Weights(0.5, 0.25, 1.0);
  const double uniform = DenoiseLoss(loss, prediction, target, 1, 3, 2);
  loss.feature_weights = {3.0f, 1.0f};
  EXPECT_NEAR(DenoiseLoss(loss, prediction, target, 1, 3, 2), 3.0 * uniform, 1e-6);
  loss.feature_weights = {1.0f, 7.0f};  // the weight of an error-free feature changes nothing
  EXPECT_NEAR(DenoiseLoss(loss, prediction, target, 1, 3, 2), uniform, 1e-6);
}

// Frame weights: each frame's squared error counts by its weight, a first difference by the
// mean of its two frames' weights, a second difference by its middle frame's.
TEST(DenoiseLoss, FrameWeightsScaleEachFramesTerms) {
  const float prediction[4] = {1, 2, 4, 8}, target[4] = {0, 0, 0, 0};
  LossConfig loss = LossConfig::Weights(0.5, 0.25, 2.0);  // dt = 0.5 s
  loss.frame_weights = {0.0f, 0.0f, 2.0f, 2.0f};
  // d^2 weighted: (16 * 2 + 64 * 2) / 4 = 40; d' = (2, 4, 8) with weights (0, 1, 2):
  // (16 + 128) / 3 = 48; d'' = (4, 8) with the middle frames' weights (0, 2): 128 / 2 = 64.
  EXPECT_NEAR(DenoiseLoss(loss, prediction, target, 1, 4, 1),
              (40.0 + 0.5 * 48.0 + 0.25 * 64.0) / 3.0, 1e-6);
  loss.frame_weights = {1.0f, 1.0f, 1.0f, 1.0f};  // all alike: the unweighted loss
  EXPECT_NEAR(DenoiseLoss(loss, prediction, target, 1, 4, 1),
              DenoiseLoss(LossConfig::Weights(0.5, 0.25, 2.0), prediction, target, 1, 4, 1), 1e-9);
}

// Stream frame weights: the frames the streaming denoiser emits, the last one most.
TEST(StreamFrameWeights, PriceAFrameByHowTheStreamUsesIt) {
  // Lookahead 0 alone: only the last frame is emitted; the others keep the floor.
  std::vector<float> w = StreamFrameWeights(4, {0}, 0.1);
  ASSERT_EQ(w.size(), 4u);
  // Use (0, 0, 0, 1), mean 0.25, floor 0.025: (0.025, 0.025, 0.025, 1) / mean 0.26875.
  EXPECT_NEAR(w[0], 0.025 / 0.26875, 1e-5);
  EXPECT_NEAR(w[3], 1.0 / 0.26875, 1e-5);
  // Lookahead 2: the last three frames, the window with k frames after the emitted one
  // weighted by 1 + k: shares 1/6, 2/6, 3/6 from the end.
  w = StreamFrameWeights(4, {2}, 0.0);
  EXPECT_NEAR(w[0], 0.0, 1e-6);
  EXPECT_NEAR(w[1] / w[3], 3.0, 1e-5);
  EXPECT_NEAR(w[2] / w[3], 2.0, 1e-5);
  // Several lookaheads add up; the weights have mean 1.
  w = StreamFrameWeights(16, {0, 4, 8});
  double mean = 0.0;
  for (float v : w) mean += v / w.size();
  EXPECT_NEAR(mean, 1.0, 1e-5);
  EXPECT_GT(w[15], w[11]);  // the last frame: 1 + 1/15 + 1/45 of the use; 4 back: 5/15 + 5/45
  EXPECT_NEAR(w[15] / w[11], (1.0 + 1.0 / 15 + 1.0 / 45) / (5.0 / 15 + 5.0 / 45), 1e-4);
  EXPECT_NEAR(w[0], w[6], 1e-6);  // never emitted: both at the floor
  EXPECT_LT(w[0], w[7]);
  EXPECT_THROW(
      [] {
        TrainConfig c;
        c.loss_lookaheads = {16};  // the window's 16 frames hold lookaheads 0-15
        c.Check();
      }(),
      InputError);
}

// Speed augmentation takes 0 < MIN <= MAX <= 4 and names itself otherwise.
TEST(TrainConfig, SpeedAugmentationIsChecked) {
  auto check = [](double lo, double hi) {
    TrainConfig c;
    c.windows.speed_min = lo;
    c.windows.speed_max = hi;
    c.Check();
  };
  EXPECT_NO_THROW(check(1, 1));
  EXPECT_NO_THROW(check(0.8, 1.25));
  for (auto [lo, hi] : {std::pair{0.0, 1.0}, {1.5, 1.2}, {1.0, 5.0}}) {
    try {
      check(lo, hi);
      ADD_FAILURE() << lo << "," << hi << " was taken";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("speed-augment"), std::string::npos) << e.what();
    }
  }
}

// Reach weights: the hips move the whole body, a wrist only its hand.
TEST(ReachWeights, PriceAJointByWhatItMoves) {
  const Bvh& clip = test::WalkClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const std::vector<float> w = ReachWeights(clip.skeleton, layout, Representation::kRot6d);
  ASSERT_EQ(static_cast<int>(w.size()), 6 * layout.num_joints());
  double mean = 0;
  for (float v : w) mean += v / w.size();
  EXPECT_NEAR(mean, 1.0, 1e-5);
  auto weight_of = [&](const std::string& name) {
    for (int f = 0; f < layout.num_joints(); ++f)
      if (layout.names[f] == name) return w[6 * f];
    ADD_FAILURE() << "no feature joint " << name;
    return 0.0f;
  };
  EXPECT_GT(weight_of("Hips"), 5 * weight_of("LowerArm_L"));
  EXPECT_GT(weight_of("UpperArm_L"), weight_of("LowerArm_L"));
  EXPECT_GT(weight_of("LowerArm_L"), weight_of("Hand_L"));
  EXPECT_GT(weight_of("Hand_L"), 0.0f);  // the floor: a leaf still counts
}

// The position term is forward kinematics: the ratio of two rotation errors' position terms
// is the ratio of how far they move the skeleton's joints (ik/fk.h), and the hips cost more
// than an upper arm for the same turn.
TEST(DenoiseLoss, ThePositionTermWeighsAnErrorByWhatItMoves) {
  const Bvh& clip = test::WalkClip();
  const Skeleton& skeleton = clip.skeleton;
  const ChannelLayout layout = ChannelLayout::FromSkeleton(skeleton);
  const int F = FeatureWidth(Representation::kRot6d, layout.num_joints());
  const double* frame = clip.motion.frame(10);
  std::vector<double> turned_frame(frame, frame + skeleton.num_channels());
  auto features_of = [&](const std::vector<double>& channels) {
    std::vector<double> angles(layout.num_angles());
    layout.AnglesFromFrame(channels.data(), angles.data());
    std::vector<float> features(F);
    EncodeWindow(Representation::kRot6d, layout, angles.data(), 1, features.data());
    return features;
  };
  const std::vector<double> original(frame, frame + skeleton.num_channels());
  const std::vector<float> target = features_of(original);
  LossConfig loss = LossConfig::Mse(1.0);
  loss.feature_weights.assign(F, 0.0f);  // the position term alone
  loss.position_weight = 1.0;
  loss.fk = KinematicsOf(skeleton, layout);
  // Position term and FK's sum of squared joint moves of a 5-degree turn of `joint`.
  auto cost = [&](const std::string& joint) {
    std::vector<double> channels = original;
    channels[skeleton.channels(skeleton.Find(joint)).rotation[0]] += 5.0;
    const std::vector<float> prediction = features_of(channels);
    WorldPose a, b;
    ForwardKinematics(skeleton, original.data(), &a);
    ForwardKinematics(skeleton, channels.data(), &b);
    double moved = 0;
    for (int j = 0; j < skeleton.num_joints(); ++j)
      moved += (b.position[j] - a.position[j]).squaredNorm();
    return std::make_pair(DenoiseLoss(loss, prediction.data(), target.data(), 1, 1, F), moved);
  };
  const auto [hips, hips_moved] = cost("Hips");
  const auto [arm, arm_moved] = cost("UpperArm_L");
  EXPECT_GT(arm, 0.0);
  EXPECT_GT(hips, 3 * arm);
  EXPECT_NEAR(hips / arm, hips_moved / arm_moved, 1e-3 * hips_moved / arm_moved);
  EXPECT_NEAR(DenoiseLoss(loss, target.data(), target.data(), 1, 1, F), 0.0, 1e-12);
}

TrainConfig TinyConfig(const std::string& name) {
  TrainConfig config;
  config.net.widths = {32, 48};
  config.net.blocks = {1, 1};
  config.epochs = 3;
  config.samples_per_epoch = 512;
  config.batch = 128;
  config.val_windows = 64;
  config.threads = 1;
  config.seed = 3;
  config.out = ::testing::TempDir() + "/" + name + ".pt";
  config.log_csv = ::testing::TempDir() + "/" + name + ".csv";
  config.checkpoint = ::testing::TempDir() + "/" + name + ".ckpt";
  std::filesystem::remove(config.checkpoint);
  return config;
}

const MotionSet& TrainSet() {
  static const MotionSet set =
      MotionSet::FromBvh({{"walk", test::WalkClip()}, {"turn", test::TurnClip()}});
  return set;
}
const MotionSet& DevSet() {
  static const MotionSet set = MotionSet::FromBvh({{"wave", test::WaveClip()}});
  return set;
}

TEST(Train, LearnsAndWritesModelLogAndCheckpoint) {
  const TrainConfig config = TinyConfig("learn");
  std::vector<EpochStats> epochs;
  TrainCallbacks callbacks;
  callbacks.epoch = [&](const EpochStats& s) { epochs.push_back(s); };
  const TrainResult result = Train(config, TrainSet(), DevSet(), callbacks);
  ASSERT_EQ(epochs.size(), 3u);
  EXPECT_EQ(result.epochs_run, 3);
  EXPECT_LT(epochs.back().train_loss, epochs.front().train_loss);
  EXPECT_GT(result.samples_per_s, 0.0);
  // The best model is on disk with its training record; the CSV has a header and 3 rows.
  const DenoiserModel model = DenoiserModel::Load(config.out);
  EXPECT_NE(model.info().training_json.find("\"seed\":3"), std::string::npos)
      << model.info().training_json;
  std::ifstream csv(config.log_csv);
  std::string line;
  int lines = 0;
  while (std::getline(csv, line)) ++lines;
  EXPECT_EQ(lines, 4);
  EXPECT_TRUE(std::filesystem::exists(config.checkpoint));
  // The best epoch is the one of the lowest validation error, each epoch says whether it beat
  // those before it, and the model on disk is the best epoch's.
  double best = INFINITY;
  int best_epoch = 0;
  for (const EpochStats& s : epochs) {
    EXPECT_EQ(s.improved, s.val_angle_mse < best) << "epoch " << s.epoch;
    if (s.val_angle_mse < best) {
      best = s.val_angle_mse;
      best_epoch = s.epoch;
    }
  }
  EXPECT_EQ(result.best_epoch, best_epoch);
  EXPECT_EQ(result.best_val_angle_mse, best);
  const nlohmann::json record = nlohmann::json::parse(model.info().training_json);
  EXPECT_EQ(record["epoch"], best_epoch);
  EXPECT_EQ(record["val_angle_mse"].get<double>(), best);
  // Learning shows on the held-out clip too.
  EXPECT_LT(best, epochs.front().val_angle_mse);
}

// --select-by loss: the best epoch is the one of the lowest validation loss, and its figures
// are in the result and the model's record.
TEST(Train, CanPickTheBestEpochByTheValidationLoss) {
  TrainConfig config = TinyConfig("by_loss");
  config.select_by_loss = true;
  config.lr = 3e-3;
  std::vector<EpochStats> epochs;
  TrainCallbacks callbacks;
  callbacks.epoch = [&](const EpochStats& s) { epochs.push_back(s); };
  const TrainResult result = Train(config, TrainSet(), DevSet(), callbacks);
  ASSERT_EQ(epochs.size(), 3u);
  double best = INFINITY;
  const EpochStats* best_epoch = nullptr;
  for (const EpochStats& s : epochs) {
    EXPECT_GT(s.val_loss, 0.0);
    EXPECT_EQ(s.improved, s.val_loss < best) << "epoch " << s.epoch;
    if (s.val_loss < best) {
      best = s.val_loss;
      best_epoch = &s;
    }
  }
  ASSERT_NE(best_epoch, nullptr);
  EXPECT_EQ(result.best_epoch, best_epoch->epoch);
  EXPECT_EQ(result.best_val_loss, best);
  EXPECT_EQ(result.best_val_angle_mse, best_epoch->val_angle_mse);
  const nlohmann::json record =
      nlohmann::json::parse(DenoiserModel::Load(config.out).info().training_json);
  EXPECT_EQ(record["selected_by"], "loss");
  EXPECT_EQ(record["val_loss"].get<double>(), best);
}

TEST(Train, IsDeterministicAndResumesExactly) {
  TrainConfig full = TinyConfig("full");
  std::vector<double> full_losses;
  TrainCallbacks record;
  record.epoch = [&](const EpochStats& s) { full_losses.push_back(s.train_loss); };
  Train(full, TrainSet(), DevSet(), record);

  // The same run, stopped after 2 epochs and resumed for the third.
  TrainConfig part = TinyConfig("part");
  part.epochs = 2;
  std::vector<double> part_losses;
  TrainCallbacks record2;
  record2.epoch = [&](const EpochStats& s) { part_losses.push_back(s.train_loss); };
  Train(part, TrainSet(), DevSet(), record2);
  part.epochs = 3;
  part.resume = true;
  Train(part, TrainSet(), DevSet(), record2);
  ASSERT_EQ(part_losses.size(), 3u);
  for (int e = 0; e < 3; ++e) EXPECT_DOUBLE_EQ(part_losses[e], full_losses[e]) << e;
}

TEST(Train, RejectsBadConfigurations) {
  TrainConfig config = TinyConfig("bad");
  config.batch = 0;
  EXPECT_THROW(Train(config, TrainSet(), DevSet()), InputError);
  config = TinyConfig("bad");
  config.resume = true;
  config.checkpoint.clear();
  EXPECT_THROW(Train(config, TrainSet(), DevSet()), InputError);
}

}  // namespace
}  // namespace mocap
