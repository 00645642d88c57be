// Training the denoiser (paper §3, §5.2): Adam on windows of clean motion corrupted with
// synthetic noise, the derivative loss or plain MSE, per-epoch validation on the dev split,
// CSV log, checkpoints, resume, early stopping. Deterministic for a given seed and thread
// count: sample i of epoch e always comes from Rng(seed, e, i).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "denoise/dataset.h"
#include "denoise/model.h"

namespace mocap {

// loss = ( mean|G - y|^2 + alpha * mean|G' - y'|^2 + beta * mean|G'' - y''|^2 ) / 3, the mean of
// the three terms, with G' = (G[t+1] - G[t]) / dt and G'' = (G[t+1] - 2 G[t] + G[t-1]) / dt^2
// over the window's frames, means over every element. With alpha = 1/900, beta = 1/810000 and
// dt = 1/30 s (the paper) each term is in the angle error's units. mse: alpha = beta = 0.
struct LossConfig {
  double alpha = 1.0 / 900.0;
  double beta = 1.0 / 810000.0;
  double dt_s = 1.0 / 30.0;
  // Per feature: each element's squared error (and its derivatives') is multiplied by its
  // feature's weight. Empty: every feature alike (the paper).
  std::vector<float> feature_weights;
  // Per frame of the window: each frame's squared error counts by its weight (a first
  // difference by the mean of its two frames', a second by its middle frame's). Empty: every
  // frame alike (the paper). See StreamFrameWeights.
  std::vector<float> frame_weights;
  // Position term (rot6d only): forward kinematics of the output and of the target, the same
  // three terms (position, velocity, acceleration with alpha and beta) on the points' positions
  // in units of the skeleton's size, times position_weight. 0: none. `fk` says how.
  double position_weight = 0.0;
  struct Kinematics {
    // Per feature joint (parents first): feature parent (-1: the top), offset from it (the sum
    // of the offsets on the way, in units of `scale`).
    std::vector<int> parent;
    std::vector<float> offset;  // 3 per joint
    // End sites (and other joints without rotation): the feature joint they hang from and
    // their offset from it.
    std::vector<int> leaf_parent;
    std::vector<float> leaf_offset;  // 3 per leaf
    double scale = 1.0;  // file units per unit of the offsets
  } fk;

  // The derivative weights and the frame period; everything else as above.
  static LossConfig Weights(double alpha, double beta, double fps) {
    LossConfig c;
    c.alpha = alpha;
    c.beta = beta;
    c.dt_s = 1.0 / fps;
    return c;
  }
  static LossConfig Deriv(double fps = 30.0) { return Weights(1.0 / 900.0, 1.0 / 810000.0, fps); }
  static LossConfig Mse(double fps = 30.0) { return Weights(0.0, 0.0, fps); }
};

// Loss weights that price a rotation error by what it moves (TrainConfig::weight_by_reach):
// a small turn of joint j by delta moves each joint below it by about delta times its distance
// from j, so the squared position error is delta^2 * sum_k |p_k - p_j|^2 over the joints k of
// j's subtree in the rest pose (offsets only). Per feature (every feature of a joint shares its
// weight), normalised to mean 1, with a floor of 0.05 so a leaf joint still counts.
std::vector<float> ReachWeights(const Skeleton& skeleton, const ChannelLayout& layout,
                                Representation representation);

// Frame weights (LossConfig::frame_weights) that price each frame of a window by how the
// streaming denoiser uses it: at lookahead L it emits each frame as the blend of the L + 1
// windows that hold it among their last L + 1 frames, the window with k frames after it weighted
// by 1 + k (StreamingDenoiser's ensemble), so the frames before the last L + 1 are never emitted.
// The weight of the frame k from the window's end is the sum over `lookaheads` of its share of
// that blend, raised to a floor of `floor` times the weights' mean (the window's early frames
// still count a little), then normalised to mean 1. Lookaheads are in samples of the window.
std::vector<float> StreamFrameWeights(int window, const std::vector<int>& lookaheads,
                                      double floor = 0.05);

// LossConfig::Kinematics of a skeleton: its rest offsets in units of the RMS distance of its
// joints from the top feature joint in the rest pose.
LossConfig::Kinematics KinematicsOf(const Skeleton& skeleton, const ChannelLayout& layout);

// The training loss (the same libtorch code the trainer runs) on plain arrays of shape
// batch x frames x features.
double DenoiseLoss(const LossConfig& loss, const float* prediction, const float* target, int batch,
                   int frames, int features);

struct TrainConfig {
  NetConfig net = NetConfig::Default(Arch::kUnet1d);
  Representation representation = Representation::kEulerUnwrapped;
  bool relative_input = true;  // ModelInfo::relative_input
  bool pose_context = true;    // ModelInfo::pose_context
  // Bounded correction (ModelInfo::max_correction) in degrees: a rotation's largest move; for
  // rot6d the bound on each feature is that angle in radians (a column of a rotation matrix
  // turned by theta moves by at most theta). 0: unbounded.
  double max_correction_deg = 0.0;
  float base_sigma_frames = 0.0f;  // ModelInfo::base_sigma_frames
  WindowConfig windows;        // window length, noise, start-up/gap augmentation
  std::string loss_name = "deriv";
  LossConfig loss = LossConfig::Deriv();
  // Weight the loss by ReachWeights (loss.feature_weights is then filled by Train).
  bool weight_by_reach = false;
  // LossConfig::position_weight; loss.fk is then filled by Train (rot6d only).
  double position_weight = 0.0;
  // Weight each frame's error by StreamFrameWeights at these lookaheads (loss.frame_weights is
  // then filled by Train). Empty: every frame alike.
  std::vector<int> loss_lookaheads;
  int epochs = 50;
  int samples_per_epoch = 200000;
  int batch = 512;
  double lr = 1e-3;
  uint64_t seed = 1;
  int threads = 2;         // libtorch intra-op threads and sample-making threads
  int val_windows = 4096;  // fixed dev windows (paper noise of `windows.noise`)
  // Which validation figure picks the best epoch (and drives patience and lr_plateau): the
  // wrapped Euler-angle MSE (the paper's), or the training loss itself. The angle MSE means
  // nothing where input and target may be different Euler triples of one rotation (the
  // chain's twins: each picks its own branch) or near gimbal lock; the loss compares features.
  bool select_by_loss = false;
  int patience = 0;        // stop after this many epochs without a better validation (0: never)
  int lr_plateau = 0;      // halve the learning rate after this many such epochs (0: never)
  std::string out;         // best model (by validation)
  std::string log_csv;     // one row per epoch
  std::string checkpoint;  // last epoch's state, for resume
  bool resume = false;
  // Fine-tuning: start from this model's weights and normalisation (its network, window and
  // representation replace `net`, `windows.window`, `representation`, `relative_input`) with a
  // fresh optimizer and validation record. "": a new model from `seed`.
  std::string init_model;
  std::string training_record;  // JSON object merged into the model's training record
  void Check() const;           // throws InputError("train", ...)
};

struct EpochStats {
  int epoch = 0;  // 1-based
  double train_loss = 0.0;
  double val_angle_mse = 0.0;  // deg^2, wrapped per-angle difference, all frames of the window
  double val_loss = 0.0;       // the training loss on the validation windows
  double lr = 0.0;
  double samples_per_s = 0.0;
  double seconds = 0.0;
  bool improved = false;
};

struct TrainProgress {
  int epoch = 0, epochs = 0;
  int64_t samples = 0, samples_per_epoch = 0;
  double samples_per_s = 0.0;
  double eta_s = 0.0;  // whole run
  double running_loss = 0.0;
};

struct TrainCallbacks {
  std::function<void(const TrainProgress&)> progress;  // every few batches
  std::function<void(const EpochStats&)> epoch;        // after each epoch
  std::function<void(const std::string&)> log;         // one-line messages
};

struct TrainResult {
  int epochs_run = 0;
  int best_epoch = 0;
  double best_val_angle_mse = 0.0;  // at the best epoch
  double best_val_loss = 0.0;       // at the best epoch
  double samples_per_s = 0.0;
  int64_t parameters = 0;
  double flops_per_window = 0.0;
};

// Trains on `train`, validates on `dev` (both with the same skeleton). Writes config.out,
// config.log_csv and config.checkpoint when they are set.
TrainResult Train(const TrainConfig& config, const MotionSet& train, const MotionSet& dev,
                  const TrainCallbacks& callbacks = {});

// Mean squared wrapped angle error (deg^2) of `model` on noisy/clean windows
// (count x window x num_angles).
double WindowAngleMse(const DenoiserModel& model, const ChannelLayout& layout, const double* noisy,
                      const double* clean, int count);

}  // namespace mocap
