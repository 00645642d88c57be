// Record a live run, replay it: the same output frames, byte for byte.
#include "service/sources/replay_source.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "capture/session.h"
#include "ik/bvh.h"
#include "ik/input_error.h"
#include "service/daemon.h"
#include "service/output/recorder.h"
#include "session.pb.h"
#include "tests/service/cli/run_command.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

std::vector<std::string> SessionFiles(const std::string& dir) {
  std::vector<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    files.push_back(entry.path().string());
  std::sort(files.begin(), files.end());  // base name first, then -001, -002, ...
  return files;
}

// Runs a recorded synthetic session to its end; returns the files it wrote (and, when asked,
// how many frame sets the live run's assembly closed with a camera missing).
std::vector<std::string> Record(Config config, const std::string& dir,
                                uint64_t* incomplete_sets = nullptr) {
  config.recording.enabled = true;
  config.recording.dir = dir;
  Daemon daemon(config);
  daemon.Start();
  EXPECT_TRUE(daemon.WaitFinished(60000));
  daemon.Stop();
  if (incomplete_sets) *incomplete_sets = daemon.stats().incomplete_sets.load();
  return SessionFiles(dir);
}

uint64_t CountOutputs(const std::vector<std::string>& files) {
  uint64_t n = 0;
  pb::SessionRecord record;
  for (const std::string& f : files) {
    SessionReader reader(f);
    while (reader.Next(&record))
      n += record.has_output() && record.output().type() == kOutputFrameType;
  }
  return n;
}

// A paced replay is a live source: a pipeline that cannot keep up drops frames (and the replay
// is no longer exact). The paced run goes at the rate it was recorded at (speed 1), which the
// machine kept up with while recording, also under the sanitizers.
Config ReplayConfig(const std::vector<std::string>& files, bool fast, double speed,
                    int subject_threads) {
  Config config = test::SyntheticConfig();
  config.input.source = SourceKind::kReplay;
  config.input.replay.files = files;
  config.input.replay.fast = fast;
  config.input.replay.speed = speed;
  config.pipeline.subject_threads = subject_threads;
  // Settings that differ from the recording's must not matter: the session's own are used.
  config.filter.kind = "none";
  config.ik.prior_weight = 1.0;
  return config;
}

std::unique_ptr<Daemon> Replay(const std::vector<std::string>& files, bool fast,
                               double speed = 8.0, int subject_threads = 0) {
  auto daemon = std::make_unique<Daemon>(ReplayConfig(files, fast, speed, subject_threads));
  daemon->Start();
  EXPECT_TRUE(daemon->WaitFinished(60000));
  daemon->Stop();
  return daemon;
}

TEST(ReplaySource, ReplayOfALiveRunReproducesItsOutputExactly) {
  // Live: real-time pacing at 4x (120 frames/s), camera drops and jitter on, so frame assembly
  // times out on the wall clock now and then.
  Config config = test::SyntheticConfig(4.0);
  config.input.synthetic.max_frames = 150;
  config.input.synthetic.camera_drop = 0.03;
  uint64_t live_incomplete = 0;
  const std::vector<std::string> files = Record(config, test::TempDir("live"), &live_incomplete);
  ASSERT_EQ(files.size(), 1u);
  const uint64_t recorded = CountOutputs(files);
  ASSERT_GE(recorded, 140u);
  // Dropped camera frames left sets incomplete: the replay must close the same ones.
  ASSERT_GT(live_incomplete, 0u);

  for (bool fast : {true, false}) {
    auto replay = Replay(files, fast, fast ? 8.0 : 1.0);
    const ReplayVerifier& v = *replay->verifier();
    EXPECT_TRUE(v.ok()) << (fast ? "fast: " : "paced: ") << v.mismatched() << " differ, first at "
                        << v.first_mismatch_sequence() << "\n"
                        << v.first_difference() << "missing " << v.missing() << " extra "
                        << v.extra();
    EXPECT_EQ(v.compared(), recorded);
    EXPECT_EQ(replay->stats().incomplete_sets.load(), live_incomplete)
        << (fast ? "fast" : "paced");
  }
}

TEST(ReplaySource, SeveralPeopleReplayExactlyWithEachSetsSolvesBesideTheNextAssociation) {
  // A replay's input comes faster than live (Processor overlap_sets): with two subject threads
  // a set's solves may go on beside the next set's association. Fast, the output is still the
  // live run's byte for byte. Paced, no frame waits for the next set (the processing thread
  // finishes the solves whenever its queue is empty): frame k is out while the cameras have
  // given 8 k views, the next set 80 ms away (12 sets a second).
  Config config = test::SyntheticConfig(4.0);
  config.input.synthetic.max_frames = 40;
  config.input.synthetic.distractor_clip = "";
  config.input.synthetic.camera_drop = 0;
  config.input.synthetic.performers = {
      {std::string(MOCAP_SOURCE_DIR) + "/data/clips/walk_normal.bvh", 0.9},
      {std::string(MOCAP_SOURCE_DIR) + "/data/clips/wave_both_hands.bvh", 1.0}};
  config.tracking.max_subjects = 3;
  config.pipeline.subject_threads = 2;
  const std::vector<std::string> files = Record(config, test::TempDir("people"));
  const uint64_t recorded = CountOutputs(files);
  ASSERT_GE(recorded, 35u);

  {
    auto fast = Replay(files, /*fast=*/true, 8.0, /*subject_threads=*/2);
    const ReplayVerifier& v = *fast->verifier();
    EXPECT_TRUE(v.ok()) << v.mismatched() << " differ, first at " << v.first_mismatch_sequence();
    EXPECT_EQ(v.compared(), recorded);
  }
  Daemon paced(ReplayConfig(files, /*fast=*/false, 0.1, /*subject_threads=*/2));
  paced.Start();
  Client client(test::ClientFor(paced));
  EXPECT_TRUE(test::FramesGoOutBeforeTheNextSet(client, 8, 2, 4));
  paced.Stop();
}

TEST(ReplaySource, RotatedFilesReplayInOrder) {
  Config config = test::SyntheticConfig();
  config.input.synthetic.realtime = false;  // as fast as the pipeline goes, nothing dropped
  config.input.synthetic.max_frames = 90;
  config.recording.rotate_mb = 0.1;
  const std::vector<std::string> files = Record(config, test::TempDir("rotated"));
  ASSERT_GE(files.size(), 3u) << "90 frames of 8 views are several times 0.1 MB";
  // Every part is a session on its own: header, config record, records.
  for (const std::string& f : files) {
    const SessionSetup setup = ReadSessionSetup(f);
    EXPECT_EQ(setup.header.rig.size(), 8);
    EXPECT_FALSE(setup.config_yaml.empty()) << f;
    EXPECT_FALSE(setup.header.skeleton_bvh.empty());
  }
  auto replay = Replay(files, true);
  const ReplayVerifier& v = *replay->verifier();
  EXPECT_TRUE(v.ok()) << v.mismatched() << " differ\n" << v.first_difference();
  EXPECT_EQ(v.compared(), 90u);
  // Without the first part the replay starts mid-stream: it cannot match.
  auto partial = Replay(std::vector<std::string>(files.begin() + 1, files.end()), true);
  EXPECT_FALSE(partial->verifier()->ok());
}

// A corrupt record ends the replay: the daemon says why (status, source_error), the verifier
// stops at it, `mocap status` prints it.
TEST(ReplaySource, ACorruptRecordIsASourceErrorInTheStatus) {
  Config config = test::SyntheticConfig();
  config.input.synthetic.realtime = false;
  config.input.synthetic.max_frames = 30;
  const std::vector<std::string> files = Record(config, test::TempDir("corrupt"));
  ASSERT_EQ(files.size(), 1u);
  {
    // The last record's last payload byte (its 4-byte checksum follows).
    std::fstream f(files[0], std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(-5, std::ios::end);
    const char byte = static_cast<char>(f.get() ^ 0x55);
    f.seekp(-5, std::ios::end);
    f.put(byte);
  }
  Config replay = test::SyntheticConfig();
  replay.input.source = SourceKind::kReplay;
  replay.input.replay.files = files;
  replay.input.replay.fast = true;
  Daemon daemon(replay);
  daemon.Start();
  ASSERT_TRUE(daemon.WaitFinished(60000));
  const std::string expected = "source replay: " + files[0] + ": byte ";
  EXPECT_EQ(daemon.source_error().rfind(expected, 0), 0u) << daemon.source_error();
  EXPECT_NE(daemon.source_error().find("corrupt record (checksum mismatch)"), std::string::npos);
  EXPECT_EQ(daemon.GetStatus().source_error(), daemon.source_error());
  EXPECT_NE(daemon.verifier()->error().find("checksum mismatch"), std::string::npos);
  EXPECT_FALSE(daemon.verifier()->ok());
  const test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " status --control-endpoint " +
                       daemon.control_endpoint());
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("input stopped: " + expected), std::string::npos) << run.output;
  daemon.Stop();
}

// A session without a frame rate is refused (it was replayed at 30 fps, whatever it was).
TEST(ReplaySource, ASessionWithoutAFrameRateIsRefused) {
  const std::string dir = test::TempDir("no_rate");
  Config config = test::SyntheticConfig();
  config.input.synthetic.realtime = false;
  config.input.synthetic.max_frames = 3;
  const std::vector<std::string> files = Record(config, dir + "/rec");
  ASSERT_EQ(files.size(), 1u);
  SessionHeader header = ReadSessionSetup(files[0]).header;
  header.frame_rate_hz = 0;
  const std::string rateless = dir + "/rateless.mocap";
  { SessionWriter writer(rateless, header); }
  Config replay = test::SyntheticConfig();
  replay.input.source = SourceKind::kReplay;
  replay.input.replay.files = {rateless};
  try {
    Daemon daemon(replay);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(rateless + ": field 'input.replay.files': "),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("no frame rate"), std::string::npos) << e.what();
  }
}

// The session keeps the skeleton file's own frame time with its rest pose (it wrote 30 fps
// whatever the file said).
TEST(ReplaySource, TheSessionsRestPoseKeepsTheSkeletonFilesFrameTime) {
  const std::string dir = test::TempDir("rest_pose_rate");
  const std::string text = ReadFileText(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const std::string hierarchy = text.substr(0, text.find("Frames:"));
  const size_t first = text.find('\n', text.find("Frame Time:")) + 1;
  const std::string first_frame = text.substr(first, text.find('\n', first) + 1 - first);
  for (const bool with_frame : {true, false}) {
    const std::string skeleton = dir + (with_frame ? "/60fps.bvh" : "/60fps_no_frames.bvh");
    std::ofstream(skeleton) << hierarchy << "Frames: " << (with_frame ? "1" : "0")
                            << "\nFrame Time:\t0.0166667\n"
                            << (with_frame ? first_frame : "");
    Config config = test::SyntheticConfig();
    config.input.synthetic.realtime = false;
    config.input.synthetic.max_frames = 5;
    config.skeleton.bvh = skeleton;
    const std::vector<std::string> files =
        Record(config, dir + (with_frame ? "/rec" : "/rec_no_frames"));
    ASSERT_EQ(files.size(), 1u);
    const std::string stored = ReadSessionSetup(files[0]).header.skeleton_bvh;
    EXPECT_NE(stored.find("Frame Time:\t0.0166667\n"), std::string::npos) << stored;
    const Bvh rest = ParseBvh(stored, "stored");
    EXPECT_DOUBLE_EQ(rest.motion.frame_time_s, 0.0166667);
    EXPECT_EQ(rest.motion.num_frames, with_frame ? 1 : 0);
  }
}

}  // namespace
}  // namespace mocap
