#include "capture/session.h"

#include <cstring>

#include "capture/crc32.h"
#include "capture/keypoint_message.h"
#include "ik/input_error.h"
#include "session.pb.h"

namespace mocap {
namespace {

void AppendVarint(uint64_t value, std::string* out) {
  while (value >= 0x80) {
    out->push_back(static_cast<char>((value & 0x7F) | 0x80));
    value >>= 7;
  }
  out->push_back(static_cast<char>(value));
}

void AppendLittleEndian32(uint32_t value, std::string* out) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((value >> (8 * i)) & 0xFF));
}

}  // namespace

void ToProto(const SessionHeader& h, pb::SessionHeader* m) {
  m->Clear();
  m->set_format_version(h.format_version);
  m->set_software_version(h.software_version);
  m->set_creation_time_unix_ns(h.creation_time_unix_ns);
  for (const Camera& c : h.rig.cameras) {
    pb::CameraCalibration* pc = m->add_cameras();
    pc->set_name(c.name);
    pc->set_width(c.width);
    pc->set_height(c.height);
    pc->set_fx(c.fx);
    pc->set_fy(c.fy);
    pc->set_cx(c.cx);
    pc->set_cy(c.cy);
    for (int i = 0; i < c.num_distortion; ++i) pc->add_distortion(c.distortion[i]);
    for (int i = 0; i < 3; ++i) pc->add_rotation_rodrigues(c.rotation_rodrigues[i]);
    for (int i = 0; i < 3; ++i) pc->add_translation_m(c.translation_m[i]);
    pc->set_fisheye(c.fisheye);
  }
  m->set_keypoint_layout(h.keypoint_layout);
  m->set_skeleton_bvh(h.skeleton_bvh);
  m->set_keypoint_map_yaml(h.keypoint_map_yaml);
  m->set_frame_rate_hz(h.frame_rate_hz);
  m->set_source(h.source);
}

SessionHeader FromProto(const pb::SessionHeader& m, const std::string& source) {
  SessionHeader h;
  h.format_version = m.format_version();
  h.software_version = m.software_version();
  h.creation_time_unix_ns = m.creation_time_unix_ns();
  for (const pb::CameraCalibration& pc : m.cameras()) {
    Camera c;
    c.name = pc.name();
    c.width = pc.width();
    c.height = pc.height();
    c.fx = pc.fx();
    c.fy = pc.fy();
    c.cx = pc.cx();
    c.cy = pc.cy();
    c.fisheye = pc.fisheye();
    c.num_distortion = pc.distortion_size();
    if (c.num_distortion > 5)
      throw InputError(source, "camera '" + c.name + "': distortion: more than 5 coefficients");
    for (int i = 0; i < c.num_distortion; ++i) c.distortion[i] = pc.distortion(i);
    if (pc.rotation_rodrigues_size() != 3 || pc.translation_m_size() != 3) {
      throw InputError(source,
                       "camera '" + c.name + "': rotation and translation need 3 values each");
    }
    for (int i = 0; i < 3; ++i) {
      c.rotation_rodrigues[i] = pc.rotation_rodrigues(i);
      c.translation_m[i] = pc.translation_m(i);
    }
    ValidateCamera(c, source);
    h.rig.cameras.push_back(c);
  }
  h.keypoint_layout = m.keypoint_layout();
  h.skeleton_bvh = m.skeleton_bvh();
  h.keypoint_map_yaml = m.keypoint_map_yaml();
  h.frame_rate_hz = m.frame_rate_hz();
  h.source = m.source();
  return h;
}

// ---------------------------------------------------------------------------------------

SessionWriter::SessionWriter(const std::string& path, const SessionHeader& header)
    : path_(path),
      rig_(header.rig),
      record_(std::make_unique<pb::SessionRecord>()),
      keypoints_(std::make_unique<pb::Keypoints2D>()) {
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_) throw InputError(path, std::string("cannot write: ") + std::strerror(errno));
  pb::SessionHeader message;
  ToProto(header, &message);
  if (std::fwrite(kSessionMagic, 1, sizeof(kSessionMagic), file_) != sizeof(kSessionMagic)) {
    throw InputError(path, "cannot write");
  }
  bytes_ = sizeof(kSessionMagic);
  WriteBytes(message.SerializeAsString());
  records_ = 0;  // the header is not counted as a record
}

SessionWriter::~SessionWriter() {
  if (file_) std::fclose(file_);
}

void SessionWriter::Close() {
  if (!file_) return;
  const bool ok = std::fflush(file_) == 0;
  std::fclose(file_);
  file_ = nullptr;
  if (!ok) throw InputError(path_, "cannot write");
}

void SessionWriter::WriteBytes(const std::string& payload) {
  if (!file_) throw CheckError("SessionWriter: write after Close()");
  MOCAP_CHECK(payload.size() <= kMaxSessionRecordBytes);
  buffer_.clear();
  AppendVarint(payload.size(), &buffer_);
  buffer_ += payload;
  AppendLittleEndian32(Crc32(payload.data(), payload.size()), &buffer_);
  if (std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size() ||
      std::fflush(file_) != 0) {
    throw InputError(path_, std::string("cannot write: ") + std::strerror(errno));
  }
  bytes_ += buffer_.size();
  ++records_;
}

void SessionWriter::Write(const pb::SessionRecord& record) {
  WriteBytes(record.SerializeAsString());
}

void SessionWriter::WriteInput(const CameraFrame2D& frame) {
  ToMessage(frame, rig_, keypoints_.get());
  WriteInputMessage(*keypoints_, frame.arrival_time_ns);
}

void SessionWriter::WriteInputMessage(const pb::Keypoints2D& message, int64_t arrival_time_ns) {
  record_->Clear();
  pb::InputFrame* input = record_->mutable_input();
  *input->mutable_keypoints() = message;
  input->set_arrival_time_ns(arrival_time_ns);
  Write(*record_);
}

void SessionWriter::WriteOutput(int64_t frame_number, int64_t time_ns, const std::string& type,
                                const std::string& data) {
  record_->Clear();
  pb::OutputFrame* output = record_->mutable_output();
  output->set_frame_number(frame_number);
  output->set_time_ns(time_ns);
  output->set_type(type);
  output->set_data(data);
  Write(*record_);
}

void SessionWriter::WriteGroundTruth(int64_t frame_number, int64_t capture_time_ns,
                                     Span<const double> channels,
                                     Span<const Eigen::Vector3d> keypoints_m) {
  record_->Clear();
  pb::GroundTruth* truth = record_->mutable_truth();
  truth->set_frame_number(frame_number);
  truth->set_capture_time_ns(capture_time_ns);
  truth->mutable_channels()->Reserve(static_cast<int>(channels.size()));
  for (double v : channels) truth->add_channels(v);
  truth->mutable_keypoints_m()->Reserve(3 * static_cast<int>(keypoints_m.size()));
  for (const Eigen::Vector3d& k : keypoints_m) {
    for (int a = 0; a < 3; ++a) truth->add_keypoints_m(k[a]);
  }
  Write(*record_);
}

// ---------------------------------------------------------------------------------------

SessionReader::SessionReader(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "rb");
  if (!file_) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  try {
    ReadHeader();
  } catch (...) {  // no destructor runs for a constructor that throws: close here
    std::fclose(file_);
    file_ = nullptr;
    throw;
  }
}

void SessionReader::ReadHeader() {
  const std::string& path = path_;
  char magic[sizeof(kSessionMagic)];
  if (std::fread(magic, 1, sizeof(magic), file_) != sizeof(magic) ||
      std::memcmp(magic, kSessionMagic, sizeof(magic)) != 0) {
    throw InputError(path, "not a mocap session file (it does not start with MOCAPSES)");
  }
  offset_ = sizeof(kSessionMagic);
  uint64_t at = 0;
  switch (ReadRecord(&payload_, &at)) {
    case Read::kRecord:
      break;
    case Read::kEnd:
    case Read::kTruncated:
      throw InputError(path, "byte " + std::to_string(at) + ": the header is missing or cut short");
  }
  pb::SessionHeader message;
  if (!message.ParseFromString(payload_)) {
    throw InputError(path, "byte " + std::to_string(at) + ": the header does not parse");
  }
  if (message.format_version() == 0 || message.format_version() > kSessionFormatVersion) {
    throw InputError(path, "format version " + std::to_string(message.format_version()) +
                               " (this program reads versions 1 to " +
                               std::to_string(kSessionFormatVersion) + ")");
  }
  header_ = FromProto(message, path);
}

SessionReader::~SessionReader() {
  if (file_) std::fclose(file_);
}

SessionReader::Read SessionReader::ReadRecord(std::string* payload, uint64_t* record_offset) {
  *record_offset = offset_;
  auto cut_short = [&](const std::string& what) {
    truncated_ = true;
    warning_ = path_ + ": byte " + std::to_string(*record_offset) +
               ": the last record is cut short (" + what + "); read the " +
               std::to_string(records_) + " records before it";
    return Read::kTruncated;
  };
  uint64_t length = 0;
  int shift = 0;
  for (int i = 0;; ++i) {
    const int byte = std::fgetc(file_);
    if (byte == EOF) {
      if (i == 0) return Read::kEnd;
      return cut_short("in its length");
    }
    ++offset_;
    if (i >= 10)
      throw InputError(path_, "byte " + std::to_string(*record_offset) + ": corrupt record length");
    length |= static_cast<uint64_t>(byte & 0x7F) << shift;
    shift += 7;
    if (!(byte & 0x80)) break;
  }
  if (length > kMaxSessionRecordBytes) {
    throw InputError(path_, "byte " + std::to_string(*record_offset) + ": corrupt record (length " +
                                std::to_string(length) + " is over the 64 MiB limit)");
  }
  payload->resize(length);
  const size_t got = length ? std::fread(payload->data(), 1, length, file_) : 0;
  offset_ += got;
  if (got != length) {
    return cut_short(std::to_string(got) + " of its " + std::to_string(length) + " bytes");
  }
  unsigned char crc_bytes[4];
  const size_t crc_got = std::fread(crc_bytes, 1, 4, file_);
  offset_ += crc_got;
  if (crc_got != 4) return cut_short("in its checksum");
  const uint32_t stored =
      static_cast<uint32_t>(crc_bytes[0]) | static_cast<uint32_t>(crc_bytes[1]) << 8 |
      static_cast<uint32_t>(crc_bytes[2]) << 16 | static_cast<uint32_t>(crc_bytes[3]) << 24;
  if (Crc32(payload->data(), payload->size()) != stored) {
    throw InputError(
        path_, "byte " + std::to_string(*record_offset) + ": corrupt record (checksum mismatch)");
  }
  return Read::kRecord;
}

bool SessionReader::Next(pb::SessionRecord* record) {
  if (truncated_) return false;
  uint64_t at = 0;
  if (ReadRecord(&payload_, &at) != Read::kRecord) return false;
  if (!record->ParseFromString(payload_)) {
    throw InputError(path_, "byte " + std::to_string(at) + ": corrupt record (does not parse)");
  }
  ++records_;
  return true;
}

void GroundTruthKeypoints(const pb::SessionRecord& record,
                          std::vector<Eigen::Vector3d>* keypoints_m) {
  const auto& v = record.truth().keypoints_m();
  keypoints_m->resize(v.size() / 3);
  for (int i = 0; i + 2 < v.size(); i += 3)
    (*keypoints_m)[i / 3] = Eigen::Vector3d(v[i], v[i + 1], v[i + 2]);
}

}  // namespace mocap
