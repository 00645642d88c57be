#include "denoise/streaming_denoiser.h"

#include <gtest/gtest.h>

#include <cmath>

#include "denoise/metrics.h"
#include "denoise/noise.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

std::shared_ptr<const DenoiserModel> Shipped() {
  static auto model =
      std::make_shared<const DenoiserModel>(DenoiserModel::Load(test::ShippedModelPath()));
  return model;
}

StreamingConfig FilterConfig(int lookahead) {
  StreamingConfig c;
  c.backend = StreamingConfig::Backend::kFilter;
  c.filter.kind = FilterKind::kGaussian;
  c.filter.sigma_frames = 1.5;
  c.lookahead = lookahead;
  c.max_subjects = 2;
  return c;
}

StreamingConfig ModelConfig(int lookahead, int subjects = 1) {
  StreamingConfig c;
  c.lookahead = lookahead;
  c.max_subjects = subjects;
  return c;
}

// Pushes one input for subject 0 (kNone for the others).
bool PushOne(StreamingDenoiser& d, const StreamInput& in, StreamOutput* out) {
  std::vector<StreamInput> inputs(1, in);
  std::vector<StreamOutput> outputs(1, *out);
  d.Push(inputs, outputs);
  *out = outputs[0];
  return out->ready;
}

// Largest change of any angle between consecutive emitted frames.
double MaxStep(const ChannelLayout& layout, const std::vector<std::vector<double>>& frames) {
  double step = 0;
  for (size_t t = 1; t < frames.size(); ++t) {
    for (int c : layout.angle_channels)
      step = std::max(step, std::fabs(WrapDeg(frames[t][c] - frames[t - 1][c])));
  }
  return step;
}

double MaxInputStep(const Bvh& clip) {
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  double step = 0;
  for (int t = 1; t < clip.motion.num_frames; ++t) {
    for (int c : layout.angle_channels) {
      step =
          std::max(step, std::fabs(WrapDeg(clip.motion.frame(t)[c] - clip.motion.frame(t - 1)[c])));
    }
  }
  return step;
}

TEST(StreamingDenoiser, EmitsFrameTOnceTPlusLookaheadArrived) {
  const Bvh& clip = test::TurnClip();
  for (const bool model : {false, true}) {
    for (int lookahead : {0, 3, 8}) {
      StreamingDenoiser d(clip.skeleton, model ? ModelConfig(lookahead) : FilterConfig(lookahead),
                          model ? Shipped() : nullptr);
      std::vector<double> buffer(clip.motion.num_channels);
      StreamOutput out;
      out.channels = buffer.data();
      for (int t = 0; t < 30; ++t) {
        StreamInput in{StreamInputKind::kFrame, clip.motion.frame(t)};
        const bool ready = PushOne(d, in, &out);
        EXPECT_EQ(ready, t >= lookahead) << t;
        if (ready) {
          EXPECT_EQ(out.frame, t - lookahead);
          EXPECT_TRUE(out.valid);
        }
        EXPECT_EQ(d.waiting(0), std::min(t + 1, lookahead));
      }
      // Flush emits the remaining frames in order, then nothing.
      for (int k = 0; k < lookahead; ++k) {
        ASSERT_TRUE(PushOne(d, StreamInput{StreamInputKind::kFlush}, &out));
        EXPECT_EQ(out.frame, 30 - lookahead + k);
      }
      EXPECT_FALSE(PushOne(d, StreamInput{StreamInputKind::kFlush}, &out));
    }
  }
}

TEST(StreamingDenoiser, StartUpGapsAndResetsCauseNoSpikes) {
  const Bvh& clip = test::WalkClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const double input_step = MaxInputStep(clip);
  for (const bool model : {false, true}) {
    StreamingConfig config = model ? ModelConfig(4) : FilterConfig(4);
    config.max_gap_frames = 6;
    StreamingDenoiser d(clip.skeleton, config, model ? Shipped() : nullptr);
    std::vector<double> buffer(clip.motion.num_channels);
    StreamOutput out;
    out.channels = buffer.data();
    std::vector<std::vector<double>> segment;
    std::vector<std::vector<std::vector<double>>> segments;
    int invalid_out = 0;
    int64_t previous = -1;
    for (int t = 0; t < 150; ++t) {
      StreamInput in{StreamInputKind::kFrame, clip.motion.frame(t)};
      if (t >= 40 && t < 45) in = StreamInput{StreamInputKind::kInvalid};  // a short gap: held
      if (t >= 70 && t < 80) in = StreamInput{StreamInputKind::kInvalid};  // a long gap: resets
      if (t == 110) in.reset = true;                                       // tracking lost
      if (PushOne(d, in, &out)) {
        if (out.frame != previous + 1 && !segment.empty()) {  // a new segment starts
          segments.push_back(segment);
          segment.clear();
        }
        previous = out.frame;
        segment.push_back(buffer);
        invalid_out += !out.valid;
      }
    }
    segments.push_back(segment);
    // The short gap's 5 frames, and the 2 held frames of the long gap emitted before it
    // exceeded max_gap_frames (6) and reset the subject; the rest were dropped.
    EXPECT_EQ(invalid_out, 7) << model;
    EXPECT_EQ(d.stats().gap_resets, 1);
    EXPECT_EQ(d.stats().resets, 2);
    EXPECT_EQ(d.stats().dropped, 4 + 4);
    ASSERT_EQ(segments.size(), 3u);
    for (const auto& s : segments) {
      // No output step larger than the clean motion's own largest step (plus the noise a
      // filter or model may leave): no jump at the start, across the held gap or after resets.
      EXPECT_LT(MaxStep(layout, s), input_step + 3.0) << model;
    }
    // Start-up frames deviate from the (clean) input no more than steady-state frames do.
    auto deviation = [&](int t) {
      double sq = 0;
      for (int c : layout.angle_channels)
        sq += std::pow(WrapDeg(segments[0][t][c] - clip.motion.frame(t)[c]), 2);
      return std::sqrt(sq / layout.num_angles());
    };
    double steady = 0;
    for (int t = 20; t < 40; ++t) steady += deviation(t) / 20;
    for (int t = 0; t < 4; ++t)
      EXPECT_LT(deviation(t), 2.0 * steady + 0.5) << model << " frame " << t;
  }
}

// Where the body is (the centroid of the top feature joint's subtree), in file units.
Eigen::Vector3d BodyCentroid(const Skeleton& skeleton, const ChannelLayout& layout,
                             const double* channels) {
  WorldPose world;
  ForwardKinematics(skeleton, channels, &world);
  const int top = layout.joints[0];
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (int j = top; j < skeleton.num_joints() && skeleton.IsAncestorOrSelf(top, j); ++j, ++n)
    sum += world.position[j];
  return sum / n;
}

// A body that stands still while its hips sway (the IK trading the hips' rotation against
// their position, as it does under noise): with the root anchored to the centroid the output
// stands still too, wherever the filtered rotations put the hips; the hips' own translation,
// smoothed alone, carries the body around with the lag of its filter.
TEST(StreamingDenoiser, AnchoredRootKeepsTheBodyOnItsCentroid) {
  const Bvh& clip = test::WalkClip();
  const Skeleton& skeleton = clip.skeleton;
  const ChannelLayout layout = ChannelLayout::FromSkeleton(skeleton);
  const JointChannels& hips = skeleton.channels(layout.joints[0]);
  ASSERT_TRUE(hips.has_position());
  const Eigen::Vector3d still = BodyCentroid(skeleton, layout, clip.motion.frame(0));
  std::vector<std::vector<double>> frames;
  for (int t = 0; t < 60; ++t) {
    std::vector<double> f(clip.motion.frame(0), clip.motion.frame(0) + clip.motion.num_channels);
    f[hips.rotation[1]] += 12.0 * std::sin(0.9 * t);  // a sway of 12 degrees at 4.3 Hz
    const Eigen::Vector3d moved = BodyCentroid(skeleton, layout, f.data()) - still;
    for (int k = 0; k < 3; ++k) f[hips.position[k]] -= moved[k];  // parent: joint_Root, still
    frames.push_back(std::move(f));
  }
  ASSERT_LT((BodyCentroid(skeleton, layout, frames[7].data()) - still).norm(), 1e-9);
  for (const bool anchored : {true, false}) {
    StreamingConfig c = FilterConfig(4);
    c.anchor_centroid = anchored;
    StreamingDenoiser d(skeleton, c);
    std::vector<double> buffer(clip.motion.num_channels);
    StreamOutput out;
    out.channels = buffer.data();
    double worst = 0;
    for (int t = 0; t < 60; ++t) {
      if (!PushOne(d, StreamInput{StreamInputKind::kFrame, frames[t].data()}, &out)) continue;
      worst = std::max(worst, (BodyCentroid(skeleton, layout, buffer.data()) - still).norm());
    }
    if (anchored) {
      EXPECT_LT(worst, 1e-6) << "cm";
    } else {
      EXPECT_GT(worst, 0.1) << "cm";  // 0.2 cm measured (2 mm), against 1e-6 anchored
    }
  }
}

TEST(StreamingDenoiser, BatchedSubjectsMatchSingleSubjects) {
  const Bvh& a = test::WalkClip();
  const Bvh& b = test::WaveClip();
  StreamingDenoiser batched(a.skeleton, ModelConfig(2, 2), Shipped());
  StreamingDenoiser single(a.skeleton, ModelConfig(2, 1), Shipped());
  std::vector<double> ba(a.motion.num_channels), bb(a.motion.num_channels),
      sa(a.motion.num_channels);
  std::vector<StreamOutput> outs(2);
  outs[0].channels = ba.data();
  outs[1].channels = bb.data();
  StreamOutput one;
  one.channels = sa.data();
  for (int t = 0; t < 60; ++t) {
    std::vector<StreamInput> in = {{StreamInputKind::kFrame, a.motion.frame(t)},
                                   {StreamInputKind::kFrame, b.motion.frame(t)}};
    batched.Push(in, outs);
    PushOne(single, in[0], &one);
    ASSERT_EQ(outs[0].ready, one.ready);
    if (one.ready) {
      EXPECT_EQ(ba, sa) << t;
    }
  }
}

// A 30 fps model on a 60 fps stream reads windows of the same time: each sample is the mean of
// two frames. On the 30 fps clip with every frame doubled, the window that ends on a frame's
// second copy is the 30 fps window exactly. That copy comes half a frame after its sample's
// middle, so it is read a quarter of a sample toward the next one (at L = 0, past the
// newest, on the slope from the one before). The 30 fps stream reads the same window's
// neighbouring sample at one frame less of lookahead (more, before the newest).
TEST(StreamingDenoiser, AModelAtTwiceItsRateReadsTheWindowsOfItsOwnRateAtEachFramesTime) {
  const Bvh& clip = test::WaveClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const int n = 60, nc = clip.motion.num_channels;
  // Frame-indexed outputs of a stream of the clip's first n frames, each `copies` times.
  auto run = [&](int lookahead, double fps, int copies) {
    StreamingConfig config = ModelConfig(lookahead);
    config.ensemble = false;  // one window per frame, the one ending `lookahead` later
    config.fps = fps;
    StreamingDenoiser denoiser(clip.skeleton, config, Shipped());
    std::vector<std::vector<double>> outputs(copies * n, std::vector<double>(nc));
    std::vector<double> buffer(nc);
    StreamOutput out;
    out.channels = buffer.data();
    for (int t = 0; t < n; ++t) {
      for (int copy = 0; copy < copies; ++copy)
        if (PushOne(denoiser, StreamInput{StreamInputKind::kFrame, clip.motion.frame(t)}, &out))
          outputs[out.frame] = buffer;
    }
    return outputs;
  };
  for (int lookahead : {0, 4}) {
    const int step = lookahead > 0 ? 1 : -1;  // toward the neighbouring sample
    const auto at30 = run(lookahead, 30, 1), neighbour = run(lookahead - step, 30, 1);
    const auto at60 = run(2 * lookahead, 60, 2);
    double worst = 0, moved = 0;
    for (int t = 1; t + lookahead + 1 < n; ++t) {
      for (int c : layout.angle_channels) {
        const double expected =
            at30[t][c] + step * 0.25 * WrapDeg(neighbour[t + step][c] - at30[t][c]);
        worst = std::max(worst, std::fabs(WrapDeg(at60[2 * t + 1][c] - expected)));
        moved = std::max(moved, std::fabs(WrapDeg(at60[2 * t + 1][c] - at30[t][c])));
      }
    }
    EXPECT_LT(worst, 1e-4) << "L " << lookahead << " degrees";
    EXPECT_GT(moved, 0.01) << "L " << lookahead << ": the reading between samples must matter";
  }
}

// With ensembling, frame t is the mean of the predictions of the L + 1 windows that hold it
// (ending at t .. t + L), each weighted by 1 + the frames it holds after t: the window that saw
// more of the frame's future counts more. Each window's own prediction is what a stream
// without ensembling emits at that lookahead. An Euler model's predictions are averaged as
// angles; a rot6d model's (models/default.pt) as 6D rotations, the mean turned into the Euler
// angles nearest the frame's input.
TEST(StreamingDenoiser, TheEnsembleWeighsEachWindowByTheFutureItSaw) {
  const Bvh& clip = test::WaveClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const int n = 40, nc = clip.motion.num_channels, L = 4;
  for (const std::string name : {"paper.pt", "default.pt"}) {
    const auto model = std::make_shared<const DenoiserModel>(
        DenoiserModel::Load(std::string(MOCAP_MODELS_DIR) + "/" + name));
    const bool rot6d = model->info().representation == Representation::kRot6d;
    ASSERT_EQ(rot6d, name == "default.pt");
    auto run = [&](int lookahead, bool ensemble) {
      StreamingConfig config = ModelConfig(lookahead);
      config.ensemble = ensemble;
      StreamingDenoiser denoiser(clip.skeleton, config, model);
      std::vector<std::vector<double>> outputs(n, std::vector<double>(nc));
      std::vector<double> buffer(nc);
      StreamOutput out;
      out.channels = buffer.data();
      for (int t = 0; t < n; ++t)
        if (PushOne(denoiser, StreamInput{StreamInputKind::kFrame, clip.motion.frame(t)}, &out))
          outputs[out.frame] = buffer;
      return outputs;
    };
    const auto ensemble = run(L, true);
    std::vector<std::vector<std::vector<double>>> single;
    for (int l = 0; l <= L; ++l) single.push_back(run(l, false));
    const int na = layout.num_angles(), width = 6 * layout.num_joints();
    std::vector<double> angles(na), mean(na), six(width), six_sum(width), input(na);
    double worst = 0, spread = 0;
    for (int t = 0; t + L < n; ++t) {
      std::fill(mean.begin(), mean.end(), 0.0);
      std::fill(six_sum.begin(), six_sum.end(), 0.0);
      double weights = 0;
      for (int l = 0; l <= L; ++l) {
        layout.AnglesFromFrame(single[l][t].data(), angles.data());
        AnglesToRot6d(layout, angles.data(), six.data());
        for (int k = 0; k < width; ++k) six_sum[k] += (1 + l) * six[k];
        for (int a = 0; a < na; ++a) mean[a] += (1 + l) * angles[a];
        weights += 1 + l;
        for (int c : layout.angle_channels)
          spread = std::max(spread, std::fabs(WrapDeg(single[l][t][c] - single[0][t][c])));
      }
      for (double& a : mean) a /= weights;
      if (rot6d) {
        for (double& v : six_sum) v /= weights;
        layout.AnglesFromFrame(clip.motion.frame(t), input.data());
        Rot6dToAngles(layout, six_sum.data(), input.data(), mean.data());
      }
      layout.AnglesFromFrame(ensemble[t].data(), angles.data());
      for (int a = 0; a < na; ++a) worst = std::max(worst, std::fabs(WrapDeg(angles[a] - mean[a])));
    }
    EXPECT_LT(worst, 1e-6) << name << ": degrees";
    EXPECT_GT(spread, 0.01) << name << ": the windows must disagree for the weights to matter";
  }
}

// StreamingConfig::ensemble_sigma_ms: each frame is blended with its neighbours' inside the
// lookahead, and only inside its segment. After a reset the output is that of a fresh stream
// given the same frames; the blend delays nothing and drops nothing (the flush included), and
// it changes the output.
TEST(StreamingDenoiser, TheBlendOfNeighbouringFramesStaysInsideItsSegment) {
  const Bvh& clip = test::WalkClip();
  const int nc = clip.motion.num_channels, L = 4;
  const auto model = std::make_shared<const DenoiserModel>(
      DenoiserModel::Load(std::string(MOCAP_MODELS_DIR) + "/default.pt"));
  // Frames first..last-1 of the clip, a reset before `reset_at`; the outputs in order.
  auto run = [&](double sigma_ms, int first, int last, int reset_at) {
    StreamingConfig config = ModelConfig(L);
    config.ensemble_sigma_ms = sigma_ms;
    StreamingDenoiser denoiser(clip.skeleton, config, model);
    std::vector<std::vector<double>> outputs;
    std::vector<double> buffer(nc);
    StreamOutput out;
    out.channels = buffer.data();
    auto push = [&](StreamInput in) {
      if (PushOne(denoiser, in, &out)) outputs.push_back(buffer);
    };
    for (int t = first; t < last; ++t) {
      if (t == reset_at) {
        while (denoiser.waiting(0) > 0) push(StreamInput{StreamInputKind::kFlush});
      }
      StreamInput in{StreamInputKind::kFrame, clip.motion.frame(t)};
      in.reset = t == reset_at;
      const int start = reset_at >= 0 && t >= reset_at ? reset_at : first;  // of the segment
      EXPECT_EQ(denoiser.waiting(0), std::min(t - start, L)) << t;
      push(in);
    }
    while (denoiser.waiting(0) > 0) push(StreamInput{StreamInputKind::kFlush});
    return outputs;
  };
  const auto blended = run(33, 0, 60, 30), fresh = run(33, 30, 60, -1);
  const auto plain = run(0, 0, 60, 30);
  ASSERT_EQ(blended.size(), 60u);
  ASSERT_EQ(plain.size(), 60u);
  ASSERT_EQ(fresh.size(), 30u);
  for (int t = 0; t < 30; ++t)
    for (int c = 0; c < nc; ++c) ASSERT_EQ(blended[30 + t][c], fresh[t][c]) << t << ", " << c;
  double changed = 0;
  for (int t = 0; t < 60; ++t)
    for (int c = 0; c < nc; ++c)
      changed = std::max(changed, std::fabs(WrapDeg(blended[t][c] - plain[t][c])));
  EXPECT_GT(changed, 0.01) << "degrees";
}

// Frame x (fractional) of frame-indexed channel vectors, linearly between the two around it
// (angles the short way round).
std::vector<double> Between(const ChannelLayout& layout,
                            const std::vector<std::vector<double>>& frames, double x) {
  const int lo = static_cast<int>(std::floor(x));
  const double w = x - lo;
  std::vector<double> out = frames[lo];
  for (size_t c = 0; c < out.size(); ++c) out[c] += w * (frames[lo + 1][c] - frames[lo][c]);
  for (int c : layout.angle_channels)
    out[c] = frames[lo][c] + w * WrapDeg(frames[lo + 1][c] - frames[lo][c]);
  return out;
}

// A 30 fps model on a 50 fps stream reads windows of its own time, each sample the mean of the
// stream over 1 2/3 frames. The stream is the 30 fps clip at each 50 fps frame's time (frame j
// spans [j, j + 1) / 50 s, as a 30 fps frame spans 1 2/3 of them). Its output is the 30 fps
// stream's output at the same times, far closer than either is to the input, and closer than
// to that output a third of a 30 fps frame later: a window read at the wrong rate, or read at
// the wrong time within it, would not be.
TEST(StreamingDenoiser, AModelAtAFractionalMultipleOfItsRateReadsWindowsOfItsOwnTime) {
  const Bvh& clip = test::WaveClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const int n = 90, nc = clip.motion.num_channels;
  std::vector<std::vector<double>> at30_in(n);
  for (int t = 0; t < n; ++t)
    at30_in[t].assign(clip.motion.frame(t), clip.motion.frame(t) + nc);
  auto run = [&](double fps, int lookahead, const std::vector<std::vector<double>>& in) {
    StreamingConfig config = ModelConfig(lookahead);
    config.fps = fps;
    StreamingDenoiser denoiser(clip.skeleton, config, Shipped());
    std::vector<std::vector<double>> outputs(in.size(), std::vector<double>(nc));
    std::vector<double> buffer(nc);
    StreamOutput out;
    out.channels = buffer.data();
    for (const std::vector<double>& frame : in)
      if (PushOne(denoiser, StreamInput{StreamInputKind::kFrame, frame.data()}, &out))
        outputs[out.frame] = buffer;
    return std::make_pair(outputs, denoiser.frames_per_sample());
  };
  const double fps = 50, q = fps / 30;
  // 50 fps frame j's middle, in 30 fps frames (frame t's middle is t).
  auto at = [&](int j) { return (j + 0.5) / q - 0.5; };
  std::vector<std::vector<double>> at50_in;
  for (int j = 0; at(j) + 1 < n; ++j)  // (the first frame before the clip's first middle)
    at50_in.push_back(Between(layout, at30_in, std::max(0.0, at(j))));
  for (int lookahead : {0, 4}) {
    const auto [at30, q30] = run(30, lookahead, at30_in);
    const auto [at50, q50] = run(fps, static_cast<int>(std::lround(lookahead * q)), at50_in);
    EXPECT_EQ(q30, 1.0);
    EXPECT_NEAR(q50, q, 1e-5);  // (the model's rate: 1 / 0.0333333 s)
    double same = 0, later = 0, effect = 0;
    int count = 0;
    // Past the start-up (a window of the segment's first frame) and before the last frames.
    for (int j = 0; j < static_cast<int>(at50_in.size()); ++j) {
      const double x = at(j);
      if (x < 20 || x + lookahead + 2 > n) continue;
      const std::vector<double> expected = Between(layout, at30, x);
      const std::vector<double> third_later = Between(layout, at30, x + 1.0 / 3);
      for (int c : layout.angle_channels) {
        same += std::pow(WrapDeg(at50[j][c] - expected[c]), 2);
        later += std::pow(WrapDeg(at50[j][c] - third_later[c]), 2);
        effect += std::pow(WrapDeg(expected[c] - at50_in[j][c]), 2);
        ++count;
      }
    }
    same = std::sqrt(same / count), later = std::sqrt(later / count);
    effect = std::sqrt(effect / count);
    std::printf(
        "L %d: 50 fps against 30 fps %.4f deg, a third later %.4f, the model's effect %.4f\n",
        lookahead, same, later, effect);
    EXPECT_GT(effect, 0.05) << "L " << lookahead << ": the model must change the clip";
    EXPECT_LT(same, 0.25 * effect) << "L " << lookahead;
    EXPECT_LT(same, 0.5 * later) << "L " << lookahead;
  }
}

TEST(StreamingDenoiser, RefusesMismatchedSkeletonsRatesAndLookaheads) {
  const Bvh tiny = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  EXPECT_THROW(StreamingDenoiser(tiny.skeleton, ModelConfig(2), Shipped()), InputError);
  StreamingConfig fast = ModelConfig(2);
  fast.fps = 14;  // below half the model's 30 fps
  EXPECT_THROW(StreamingDenoiser(test::WalkClip().skeleton, fast, Shipped()), InputError);
  fast.fps = 60;
  EXPECT_EQ(StreamingDenoiser(test::WalkClip().skeleton, fast, Shipped()).frames_per_sample(), 2);
  fast.lookahead = 32;  // 2 x 16 frames at 60 fps: beyond the window's 0.53 s
  EXPECT_THROW(StreamingDenoiser(test::WalkClip().skeleton, fast, Shipped()), InputError);
  fast.fps = 50;  // 16 samples of 1 2/3 frames: 26 2/3 frames, so a lookahead of 0..25
  fast.lookahead = 25;
  EXPECT_NEAR(StreamingDenoiser(test::WalkClip().skeleton, fast, Shipped()).frames_per_sample(),
              5.0 / 3, 1e-5);
  fast.lookahead = 26;
  EXPECT_THROW(StreamingDenoiser(test::WalkClip().skeleton, fast, Shipped()), InputError);
  EXPECT_THROW(StreamingDenoiser(test::WalkClip().skeleton, ModelConfig(16), Shipped()),
               InputError);
  EXPECT_THROW(StreamingDenoiser(test::WalkClip().skeleton, ModelConfig(2), nullptr), InputError);
  StreamingConfig blend = ModelConfig(2);
  blend.ensemble_sigma_ms = -1;
  EXPECT_THROW(StreamingDenoiser(test::WalkClip().skeleton, blend, Shipped()), InputError);
}

// The shipped model on a motion of the test split (never trained on), with the paper's noise:
// random noise of sigma 8 degrees and spikes borrowed from another clip.
TEST(ShippedModel, LowersTheErrorOfANoisyClipWellBelowTheNoise) {
  const Bvh& clip = test::WaveClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const int na = layout.num_angles(), frames = clip.motion.num_frames, C = layout.num_channels;
  std::vector<double> angles(static_cast<size_t>(frames) * na);
  for (int t = 0; t < frames; ++t) layout.AnglesFromFrame(clip.motion.frame(t), &angles[t * na]);
  const Bvh& donor = test::WalkClip();
  std::vector<double> donor_angles(static_cast<size_t>(donor.motion.num_frames) * na);
  for (int t = 0; t < donor.motion.num_frames; ++t)
    layout.AnglesFromFrame(donor.motion.frame(t), &donor_angles[t * na]);
  const std::vector<AngleClip> donors = {{donor_angles.data(), donor.motion.num_frames}};
  NoiseConfig noise;
  std::vector<uint8_t> mask(angles.size(), 0);
  Rng rng(2024);
  for (int b = 0; b < frames; b += 16)
    AddSpikes(layout, noise, donors, -1, angles.data(), frames, b, std::min(frames, b + 16),
              mask.data(), rng);
  AddRandomNoise(layout, RandomNoiseKind::kCorrected, 8.0, angles.data(), frames, rng);
  std::vector<double> noisy = clip.motion.values;
  for (int t = 0; t < frames; ++t) layout.AnglesToFrame(&angles[t * na], &noisy[t * C]);

  MetricsAccumulator before(clip.skeleton, layout, 10.0);
  before.AddClip(clip.motion.values.data(), noisy.data(), mask.data(), frames);
  for (int lookahead : {0, 8}) {
    StreamingDenoiser d(clip.skeleton, ModelConfig(lookahead), Shipped());
    std::vector<double> denoised(noisy.size()), buffer(C);
    StreamOutput out;
    out.channels = buffer.data();
    int emitted = 0;
    for (int t = 0; emitted < frames; ++t) {
      const StreamInput in = t < frames ? StreamInput{StreamInputKind::kFrame, &noisy[t * C]}
                                        : StreamInput{StreamInputKind::kFlush};
      if (PushOne(d, in, &out)) {
        std::copy(buffer.begin(), buffer.end(), denoised.begin() + out.frame * C);
        ++emitted;
      }
    }
    MetricsAccumulator after(clip.skeleton, layout, 10.0);
    after.AddClip(clip.motion.values.data(), denoised.data(), mask.data(), frames);
    const double ratio = after.Result().angle_rmse_deg / before.Result().angle_rmse_deg;
    // Well below the noise on this one clip (measured 0.64 at L = 0, 0.60 at L = 8). The
    // targets (0.70 at L = 0, 0.60 at L = 8) are for the 210 dev files, where
    // `mocap eval-denoise` measures 0.45 and 0.39; one short clip varies more.
    EXPECT_LT(ratio, lookahead == 0 ? 0.7 : 0.65)
        << "lookahead " << lookahead << ": " << before.Result().angle_rmse_deg << " -> "
        << after.Result().angle_rmse_deg << " deg";
    RecordProperty("ratio_lookahead_" + std::to_string(lookahead), std::to_string(ratio));
  }
}

}  // namespace
}  // namespace mocap
