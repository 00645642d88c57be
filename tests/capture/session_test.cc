#include "capture/session.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "capture/crc32.h"
#include "capture/keypoint_message.h"
#include "ik/input_error.h"
#include "session.pb.h"
#include "tests/capture/test_util.h"

namespace mocap {
namespace {

SessionHeader Header() {
  SessionHeader h;
  h.software_version = "mocap test";
  h.creation_time_unix_ns = 1'765'000'000'000'000'000;
  h.rig = test::TestRing(3);
  h.keypoint_layout = "HALPE_26";
  h.skeleton_bvh = "HIERARCHY\nROOT a\n{\n}\n";
  h.frame_rate_hz = 30.0;
  h.source = "session_test";
  return h;
}

CameraFrame2D Frame(int camera, int64_t n) {
  CameraFrame2D f;
  f.camera = camera;
  f.frame_number = n;
  f.capture_time_ns = n * 33'333'333;
  f.arrival_time_ns = f.capture_time_ns + 5'000'000 + camera;
  f.Resize(&Halpe26(), 1);
  for (int k = 0; k < 26; ++k) f.person(0)[k] = Keypoint2D{100.0f + k + camera, 50.0f + n, 0.8f};
  f.track_ids[0] = 1;
  return f;
}

std::string Bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// 5 frames x 3 cameras of input, an output and a ground-truth record per frame.
void WriteSession(const std::string& path, std::vector<uint64_t>* record_ends = nullptr) {
  SessionWriter w(path, Header());
  if (record_ends) record_ends->push_back(w.bytes_written());
  for (int n = 0; n < 5; ++n) {
    for (int c = 0; c < 3; ++c) {
      w.WriteInput(Frame(c, n));
      if (record_ends) record_ends->push_back(w.bytes_written());
    }
    w.WriteOutput(n, n * 100, "mocap.pb.Frame",
                  std::string("\x08\x01\x10", 3) + static_cast<char>(n));
    if (record_ends) record_ends->push_back(w.bytes_written());
    const std::vector<double> channels = {1.0 * n, 2.0, 3.0};
    const std::vector<Eigen::Vector3d> keypoints = {Eigen::Vector3d(n, 1, 2),
                                                    Eigen::Vector3d(std::nan(""), 0, 0)};
    w.WriteGroundTruth(n, n * 33'333'333, channels, keypoints);
    if (record_ends) record_ends->push_back(w.bytes_written());
  }
  EXPECT_EQ(w.records_written(), 25u);
}

TEST(Crc32, KnownValue) {
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("", 0), 0u);
  // Continuing from a previous CRC equals one pass.
  EXPECT_EQ(Crc32("56789", 5, Crc32("1234", 4)), 0xCBF43926u);
}

TEST(Session, RoundTrip) {
  test::TempDir dir("session");
  const std::string path = dir.Path("s.mocap");
  WriteSession(path);
  SessionReader r(path);
  const SessionHeader& h = r.header();
  EXPECT_EQ(h.format_version, kSessionFormatVersion);
  EXPECT_EQ(h.software_version, "mocap test");
  EXPECT_EQ(h.creation_time_unix_ns, 1'765'000'000'000'000'000);
  EXPECT_EQ(h.keypoint_layout, "HALPE_26");
  EXPECT_EQ(h.skeleton_bvh, Header().skeleton_bvh);
  EXPECT_EQ(h.frame_rate_hz, 30.0);
  ASSERT_EQ(h.rig.size(), 3);
  EXPECT_EQ(h.rig.cameras[1].name, "cam_02");
  EXPECT_EQ(h.rig.cameras[1].translation_m, Header().rig.cameras[1].translation_m);
  EXPECT_EQ(h.rig.cameras[1].distortion, Header().rig.cameras[1].distortion);

  Keypoints2DDecoder decoder(h.rig, Halpe26());
  pb::SessionRecord record;
  CameraFrame2D frame;
  int inputs = 0, outputs = 0, truths = 0;
  while (r.Next(&record)) {
    switch (record.record_case()) {
      case pb::SessionRecord::kInput: {
        ASSERT_TRUE(decoder.FromMessage(record.input().keypoints(),
                                        record.input().arrival_time_ns(), &frame));
        const CameraFrame2D expected = Frame(inputs % 3, inputs / 3);
        EXPECT_EQ(frame.camera, expected.camera);
        EXPECT_EQ(frame.frame_number, expected.frame_number);
        EXPECT_EQ(frame.capture_time_ns, expected.capture_time_ns);
        EXPECT_EQ(frame.arrival_time_ns, expected.arrival_time_ns);
        EXPECT_EQ(frame.person(0)[25].x, expected.person(0)[25].x);
        ++inputs;
        break;
      }
      case pb::SessionRecord::kOutput:
        EXPECT_EQ(record.output().frame_number(), outputs);
        EXPECT_EQ(record.output().type(), "mocap.pb.Frame");
        EXPECT_EQ(record.output().data().size(), 4u);
        ++outputs;
        break;
      case pb::SessionRecord::kTruth: {
        EXPECT_EQ(record.truth().channels(0), truths);
        std::vector<Eigen::Vector3d> k;
        GroundTruthKeypoints(record, &k);
        ASSERT_EQ(k.size(), 2u);
        EXPECT_EQ(k[0], Eigen::Vector3d(truths, 1, 2));
        EXPECT_TRUE(std::isnan(k[1].x()));
        ++truths;
        break;
      }
      default:
        ADD_FAILURE() << "empty record";
    }
  }
  EXPECT_EQ(inputs, 15);
  EXPECT_EQ(outputs, 5);
  EXPECT_EQ(truths, 5);
  EXPECT_FALSE(r.truncated());
  EXPECT_EQ(r.records_read(), 25u);
}

TEST(Session, AFileCutShortReadsUpToItsLastWholeRecord) {
  test::TempDir dir("session_cut");
  const std::string path = dir.Path("s.mocap");
  std::vector<uint64_t> ends;  // file size after the header and after each record
  WriteSession(path, &ends);
  const std::string bytes = Bytes(path);
  ASSERT_EQ(bytes.size(), ends.back());
  // Cut at every byte inside the last three records, and at a few record boundaries.
  for (uint64_t size = ends[ends.size() - 4]; size < bytes.size(); ++size) {
    const std::string cut = dir.Path("cut.mocap");
    WriteBytes(cut, bytes.substr(0, size));
    SessionReader r(cut);
    pb::SessionRecord record;
    uint64_t n = 0;
    while (r.Next(&record)) ++n;
    const uint64_t whole = std::upper_bound(ends.begin(), ends.end(), size) - ends.begin() - 1;
    EXPECT_EQ(n, whole) << "cut at " << size;
    const bool at_boundary = std::find(ends.begin(), ends.end(), size) != ends.end();
    EXPECT_EQ(r.truncated(), !at_boundary) << "cut at " << size;
    if (!at_boundary) {
      EXPECT_NE(r.warning().find("byte " + std::to_string(ends[whole])), std::string::npos)
          << r.warning();
      EXPECT_NE(r.warning().find("cut short"), std::string::npos) << r.warning();
    }
  }
}

TEST(Session, ACorruptRecordIsAnErrorWithItsOffset) {
  test::TempDir dir("session_corrupt");
  const std::string path = dir.Path("s.mocap");
  std::vector<uint64_t> ends;
  WriteSession(path, &ends);
  std::string bytes = Bytes(path);
  // Flip a byte inside the 7th record's payload.
  const uint64_t start = ends[6];
  bytes[start + 5] ^= 0x20;
  WriteBytes(dir.Path("bad.mocap"), bytes);
  SessionReader r(dir.Path("bad.mocap"));
  pb::SessionRecord record;
  int n = 0;
  try {
    while (r.Next(&record)) ++n;
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(n, 6);
    EXPECT_NE(std::string(e.what()).find("byte " + std::to_string(start) +
                                         ": corrupt record (checksum mismatch)"),
              std::string::npos)
        << e.what();
  }
}

TEST(Session, RejectsOtherFilesAndNewerVersions) {
  test::TempDir dir("session_other");
  WriteBytes(dir.Path("other.bin"), "not a session at all");
  EXPECT_THROW(SessionReader(dir.Path("other.bin")), InputError);
  EXPECT_THROW(SessionReader(dir.Path("missing.mocap")), InputError);
  WriteBytes(dir.Path("magic_only.mocap"), std::string(kSessionMagic, 8));
  EXPECT_THROW(SessionReader(dir.Path("magic_only.mocap")), InputError);
  // A header claiming version 2.
  SessionHeader h = Header();
  h.format_version = 2;
  { SessionWriter w(dir.Path("v2.mocap"), h); }
  try {
    SessionReader r(dir.Path("v2.mocap"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("format version 2"), std::string::npos) << e.what();
  }
}

// Found by the session fuzzer: a file refused in the constructor kept its descriptor open (no
// destructor runs when a constructor throws), so a daemon refusing bad files ran out of them.
TEST(Session, ARefusedFileIsClosed) {
  test::TempDir dir("session_refused");
  WriteBytes(dir.Path("magic_only.mocap"), std::string(kSessionMagic, 8));
  auto open_descriptors = [] {
    return std::distance(std::filesystem::directory_iterator("/proc/self/fd"),
                         std::filesystem::directory_iterator());
  };
  const auto before = open_descriptors();
  for (int i = 0; i < 50; ++i)
    EXPECT_THROW(SessionReader(dir.Path("magic_only.mocap")), InputError);
  EXPECT_EQ(open_descriptors(), before);
}

TEST(Session, WriterLeavesAReadableFileWhileOpen) {
  test::TempDir dir("session_open");
  const std::string path = dir.Path("live.mocap");
  SessionWriter w(path, Header());
  w.WriteInput(Frame(0, 0));
  w.WriteInput(Frame(1, 0));
  // Not closed (as if the process were killed now): everything written so far is there.
  SessionReader r(path);
  pb::SessionRecord record;
  int n = 0;
  while (r.Next(&record)) ++n;
  EXPECT_EQ(n, 2);
  EXPECT_FALSE(r.truncated());
}

}  // namespace
}  // namespace mocap
