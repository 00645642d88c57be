// Session files: a recorded capture session, replayable through the same stages.
// The format is documented in docs/session-format.md and its schema in proto/session.proto:
// "MOCAPSES", then records of [varint length][protobuf bytes][CRC-32, 4 bytes little-endian],
// the first a pb::SessionHeader, every later one a pb::SessionRecord (an input 2D frame with
// its arrival time, an output frame, or ground truth).
//
// The writer flushes every record to the operating system, so a process killed while
// recording leaves a file that reads up to its last whole record. The reader stops at a
// record cut short with a warning, and throws for a corrupt record, naming its byte offset.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "ik/span.h"

namespace mocap {

namespace pb {
class Keypoints2D;
class SessionHeader;
class SessionRecord;
}  // namespace pb

inline constexpr uint32_t kSessionFormatVersion = 1;
inline constexpr char kSessionMagic[8] = {'M', 'O', 'C', 'A', 'P', 'S', 'E', 'S'};
inline constexpr uint32_t kMaxSessionRecordBytes = 64u << 20;

struct SessionHeader {
  uint32_t format_version = kSessionFormatVersion;
  std::string software_version;
  int64_t creation_time_unix_ns = 0;
  Rig rig;
  std::string keypoint_layout;
  std::string skeleton_bvh;       // optional
  std::string keypoint_map_yaml;  // optional
  double frame_rate_hz = 0.0;
  std::string source;
};

void ToProto(const SessionHeader& header, pb::SessionHeader* message);
// Throws InputError (source `source`) when the header's cameras are not valid.
SessionHeader FromProto(const pb::SessionHeader& message, const std::string& source);

class SessionWriter {
 public:
  // Creates (or truncates) `path` and writes the magic and the header. Throws InputError
  // naming the path when it cannot.
  SessionWriter(const std::string& path, const SessionHeader& header);
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  // One camera frame as it arrived (its arrival_time_ns included); camera named from the rig.
  void WriteInput(const CameraFrame2D& frame);
  void WriteInputMessage(const pb::Keypoints2D& message, int64_t arrival_time_ns);
  // An output frame, kept opaque: `data` holds a serialised message of full name `type`.
  void WriteOutput(int64_t frame_number, int64_t time_ns, const std::string& type,
                   const std::string& data);
  void WriteGroundTruth(int64_t frame_number, int64_t capture_time_ns, Span<const double> channels,
                        Span<const Eigen::Vector3d> keypoints_m);
  void Write(const pb::SessionRecord& record);
  // Flushes and closes; later writes throw. The destructor closes too.
  void Close();

  const std::string& path() const { return path_; }
  uint64_t records_written() const { return records_; }
  uint64_t bytes_written() const { return bytes_; }

 private:
  void WriteBytes(const std::string& payload);

  std::string path_;
  std::FILE* file_ = nullptr;
  Rig rig_;
  std::unique_ptr<pb::SessionRecord> record_;
  std::unique_ptr<pb::Keypoints2D> keypoints_;
  std::string buffer_;
  uint64_t records_ = 0;
  uint64_t bytes_ = 0;
};

class SessionReader {
 public:
  // Opens `path` and reads its header. Throws InputError naming the path: not a session file,
  // a format version newer than this program's, a header cut short or corrupt.
  explicit SessionReader(const std::string& path);
  ~SessionReader();
  SessionReader(const SessionReader&) = delete;
  SessionReader& operator=(const SessionReader&) = delete;

  const SessionHeader& header() const { return header_; }
  // The next record. False at the end of the file, or at a record cut short (truncated() is
  // then true and warning() says where). Throws InputError "path: byte N: ..." for a corrupt
  // record: a checksum mismatch, bytes that do not parse, a length over 64 MiB.
  bool Next(pb::SessionRecord* record);

  bool truncated() const { return truncated_; }
  const std::string& warning() const { return warning_; }
  uint64_t records_read() const { return records_; }
  uint64_t offset() const { return offset_; }  // byte offset of the next record

 private:
  enum class Read { kRecord, kEnd, kTruncated };
  Read ReadRecord(std::string* payload, uint64_t* record_offset);
  void ReadHeader();  // the magic and the header record; throws InputError

  std::string path_;
  std::FILE* file_ = nullptr;
  SessionHeader header_;
  std::string payload_;
  uint64_t offset_ = 0;
  uint64_t records_ = 0;
  bool truncated_ = false;
  std::string warning_;
};

// The ground truth of a record as plain data (keypoints_m: x, y, z triplets).
void GroundTruthKeypoints(const pb::SessionRecord& record,
                          std::vector<Eigen::Vector3d>* keypoints_m);

}  // namespace mocap
