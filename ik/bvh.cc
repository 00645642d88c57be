#include "ik/bvh.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>

#include "ik/input_error.h"

namespace mocap {
namespace {

bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// Parses a finite double spanning all of `token`.
bool ParseDouble(std::string_view token, double* value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data(), end, *value);
  return ec == std::errc() && ptr == end && std::isfinite(*value);
}

// A cursor over BVH text that knows its line number.
class BvhLexer {
 public:
  BvhLexer(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  // The next whitespace-separated token, crossing line breaks; empty at end of input.
  std::string_view Next() {
    SkipSpace(/*cross_lines=*/true);
    // At end of input, errors point at the last line that held anything.
    token_line_ = pos_ < text_.size() ? line_ : last_token_line_;
    last_token_line_ = token_line_;
    const size_t start = pos_;
    while (pos_ < text_.size() && !IsBlank(text_[pos_]) && text_[pos_] != '\n') ++pos_;
    return text_.substr(start, pos_ - start);
  }

  std::string_view Expect(const char* what) {
    std::string_view token = Next();
    if (token.empty()) Fail(std::string("file ends where ") + what + " was expected");
    return token;
  }

  void ExpectKeyword(std::string_view keyword) {
    std::string_view token = Next();
    if (token != keyword) {
      Fail("expected '" + std::string(keyword) + "', found " +
           (token.empty() ? std::string("end of file") : "'" + std::string(token) + "'"));
    }
  }

  double ExpectNumber(const char* what) {
    std::string_view token = Expect(what);
    double value;
    if (!ParseDouble(token, &value))
      Fail(std::string(what) + ": '" + std::string(token) + "' is not a finite number");
    return value;
  }

  // The rest of the current line, trimmed (names may hold spaces).
  std::string_view RestOfLine() {
    SkipSpace(/*cross_lines=*/false);
    token_line_ = line_;
    last_token_line_ = line_;
    const size_t start = pos_;
    while (pos_ < text_.size() && text_[pos_] != '\n') ++pos_;
    std::string_view rest = text_.substr(start, pos_ - start);
    while (!rest.empty() && IsBlank(rest.back())) rest.remove_suffix(1);
    return rest;
  }

  // Moves to the start of the next line that holds anything; false at end of input.
  bool NextNonBlankLine() {
    SkipSpace(/*cross_lines=*/true);
    return pos_ < text_.size();
  }

  bool AtLineEnd() {
    SkipSpace(/*cross_lines=*/false);
    return pos_ >= text_.size() || text_[pos_] == '\n';
  }

  int line() const { return token_line_; }
  // Bytes not read yet.
  size_t remaining() const { return text_.size() - pos_; }

  [[noreturn]] void Fail(const std::string& message) const {
    throw InputError(source_, token_line_, message);
  }

 private:
  void SkipSpace(bool cross_lines) {
    while (pos_ < text_.size()) {
      const char c = text_[pos_];
      if (c == '\n') {
        if (!cross_lines) return;
        ++line_;
      } else if (!IsBlank(c)) {
        return;
      }
      ++pos_;
    }
  }

  std::string_view text_;
  const std::string& source_;
  size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 1;
  int last_token_line_ = 1;
};

// Parses the body of a joint after its opening brace, up to and including the closing one.
void ParseJointBody(BvhLexer& lex, RawJoint& joint, int depth) {
  if (depth > 256) lex.Fail("hierarchy nested deeper than 256 joints");
  bool has_offset = false;
  bool has_channels = false;
  for (;;) {
    std::string_view token = lex.Next();
    if (token.empty()) lex.Fail("file ends inside joint '" + joint.name + "' (unbalanced braces)");
    if (token == "}") break;
    if (token == "MOTION" || token == "ROOT")
      lex.Fail("'" + std::string(token) + "' inside joint '" + joint.name + "': unbalanced braces (a '}' is missing)");
    if (token == "OFFSET") {
      if (has_offset) lex.Fail("second OFFSET in joint '" + joint.name + "'");
      for (int a = 0; a < 3; ++a) joint.offset[a] = lex.ExpectNumber("OFFSET value");
      has_offset = true;
    } else if (token == "CHANNELS") {
      if (joint.is_end_site) lex.Fail("CHANNELS inside an End Site");
      if (has_channels) lex.Fail("second CHANNELS in joint '" + joint.name + "'");
      const double count = lex.ExpectNumber("channel count");
      if (count < 0 || count > 6 || count != std::floor(count))
        lex.Fail("channel count must be an integer from 0 to 6");
      for (int c = 0; c < static_cast<int>(count); ++c) {
        if (lex.AtLineEnd())
          lex.Fail("CHANNELS " + std::to_string(static_cast<int>(count)) + " lists only " +
                   std::to_string(c) + " channel names");
        std::string_view name = lex.Next();
        ChannelType type;
        if (!ParseChannelName(name, &type)) lex.Fail("unknown channel '" + std::string(name) + "'");
        joint.channels.push_back(type);
      }
      if (!lex.AtLineEnd())
        lex.Fail("CHANNELS " + std::to_string(static_cast<int>(count)) + " lists more channel names");
      has_channels = true;
    } else if (token == "JOINT" || token == "End") {
      if (joint.is_end_site) lex.Fail("an End Site cannot have children");
      RawJoint child;
      if (token == "End") {
        lex.ExpectKeyword("Site");
        child.is_end_site = true;
        child.name = joint.name;
      } else {
        std::string_view name = lex.RestOfLine();
        if (name.size() >= 1 && name.back() == '{') lex.Fail("put the '{' on its own line");
        if (name.empty()) lex.Fail("JOINT without a name");
        child.name = std::string(name);
      }
      lex.ExpectKeyword("{");
      ParseJointBody(lex, child, depth + 1);
      joint.children.push_back(std::move(child));
    } else {
      lex.Fail("unknown keyword '" + std::string(token) + "' in joint '" + joint.name + "'");
    }
  }
  if (!has_offset) lex.Fail("joint '" + joint.name + "' has no OFFSET");
}

void AppendNumber(std::string& out, double value) {
  char buf[64];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::fixed, 6);
  if (ec != std::errc()) {  // |value| too large for fixed: fall back to scientific
    ptr = std::to_chars(buf, buf + sizeof(buf), value, std::chars_format::scientific, 9).ptr;
    out.append(buf, ptr);
    return;
  }
  // Trim trailing zeros and a bare point; "-0" becomes "0".
  char* end = ptr;
  while (end > buf && end[-1] == '0') --end;
  if (end > buf && end[-1] == '.') --end;
  std::string_view text(buf, end - buf);
  if (text == "-0" || text.empty()) text = "0";
  out.append(text);
}

void FormatJoint(const Skeleton& skeleton, int j, int depth, std::string& out) {
  const std::string indent(depth, '\t');
  if (skeleton.is_end_site(j)) {
    out += indent + "End Site\n";
  } else {
    out += indent + (j == 0 ? "ROOT " : "JOINT ") + skeleton.name(j) + "\n";
  }
  out += indent + "{\n";
  out += indent + "\tOFFSET";
  for (int a = 0; a < 3; ++a) {
    out += ' ';
    AppendNumber(out, skeleton.offset(j)[a]);
  }
  out += '\n';
  if (!skeleton.is_end_site(j)) {
    const auto& types = skeleton.channel_types(j);
    out += indent + "\tCHANNELS " + std::to_string(types.size());
    for (ChannelType type : types) out += ' ' + ChannelName(type);
    out += '\n';
  }
  for (int c = j + 1; c < skeleton.num_joints(); ++c) {
    if (skeleton.parent(c) == j) FormatJoint(skeleton, c, depth + 1, out);
  }
  out += indent + "}\n";
}

}  // namespace

std::string ReadFileText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(path, "read error");
  return text.str();
}

namespace {

Bvh Parse(std::string_view text, const std::string& source, bool require_frames) {
  BvhLexer lex(text, source);
  lex.ExpectKeyword("HIERARCHY");
  lex.ExpectKeyword("ROOT");
  RawSkeleton raw;
  std::string_view root_name = lex.RestOfLine();
  if (root_name.empty()) lex.Fail("ROOT without a name");
  raw.root.name = std::string(root_name);
  lex.ExpectKeyword("{");
  ParseJointBody(lex, raw.root, 0);

  std::string_view token = lex.Next();
  if (token == "ROOT") lex.Fail("a second ROOT: files with several skeletons are not supported");
  if (token == "}") lex.Fail("unbalanced braces: '}' without a joint");
  if (token != "MOTION")
    lex.Fail("expected 'MOTION', found " + (token.empty() ? std::string("end of file") : "'" + std::string(token) + "'"));

  Bvh bvh;
  try {
    bvh.skeleton = Skeleton::Build(raw);
  } catch (const InputError& e) {
    throw InputError(source, lex.line(), e.what());
  }
  Motion& motion = bvh.motion;
  motion.num_channels = bvh.skeleton.num_channels();

  lex.ExpectKeyword("Frames:");
  const double frames = lex.ExpectNumber("frame count");
  if (frames < 0 || frames != std::floor(frames) || frames > 1e8)
    lex.Fail("frame count must be a non-negative integer");
  if (require_frames && frames == 0) lex.Fail("the clip has no frames ('Frames: 0')");
  motion.num_frames = static_cast<int>(frames);
  if (lex.Next() != "Frame") lex.Fail("missing 'Frame Time:' after 'Frames:'");
  lex.ExpectKeyword("Time:");
  motion.frame_time_s = lex.ExpectNumber("Frame Time");
  if (motion.frame_time_s <= 0) lex.Fail("Frame Time must be positive");
  if (!lex.AtLineEnd()) lex.Fail("unexpected text after Frame Time");

  // 'Frames:' is only a claim: the values grow as frames are read, reserved up to what the
  // bytes that follow can hold (every value takes a character and a separator, but the last).
  const size_t declared = static_cast<size_t>(motion.num_frames) * motion.num_channels;
  motion.values.reserve(std::min(declared, lex.remaining() / 2 + 1));
  for (int f = 0; f < motion.num_frames; ++f) {
    if (!lex.NextNonBlankLine())
      lex.Fail("file ends after " + std::to_string(f) + " of " + std::to_string(motion.num_frames) +
               " frames");
    motion.values.resize(static_cast<size_t>(f + 1) * motion.num_channels);
    double* values = motion.frame(f);
    int count = 0;
    while (!lex.AtLineEnd()) {
      std::string_view value_text = lex.Next();
      if (count == motion.num_channels)
        lex.Fail("frame " + std::to_string(f) + " has more than " +
                 std::to_string(motion.num_channels) + " values");
      if (!ParseDouble(value_text, &values[count]))
        lex.Fail("frame " + std::to_string(f) + ", channel " + std::to_string(count) + ": '" +
                 std::string(value_text) + "' is not a finite number");
      ++count;
    }
    if (count != motion.num_channels)
      lex.Fail("frame " + std::to_string(f) + " has " + std::to_string(count) + " values, expected " +
               std::to_string(motion.num_channels));
  }
  if (lex.NextNonBlankLine()) {
    lex.Next();
    lex.Fail("data after the " + std::to_string(motion.num_frames) + " frames that 'Frames:' declares");
  }
  return bvh;
}

}  // namespace

Bvh ParseBvh(std::string_view text, const std::string& source) {
  return Parse(text, source, /*require_frames=*/false);
}

Bvh ParseBvhClip(std::string_view text, const std::string& source) {
  return WithoutOffsetPositions(Parse(text, source, /*require_frames=*/true));
}

Bvh ReadBvh(const std::string& path) { return ParseBvh(ReadFileText(path), path); }

Bvh ReadBvhClip(const std::string& path) { return ParseBvhClip(ReadFileText(path), path); }

std::string FormatBvh(const Skeleton& skeleton, const Motion& motion) {
  if (motion.num_channels != skeleton.num_channels())
    throw CheckError("FormatBvh: motion has " + std::to_string(motion.num_channels) +
                     " channels, skeleton " + std::to_string(skeleton.num_channels()));
  std::string out = "HIERARCHY\n";
  if (skeleton.num_joints() > 0) FormatJoint(skeleton, 0, 0, out);
  out += "MOTION\nFrames: " + std::to_string(motion.num_frames) + "\nFrame Time: ";
  char frame_time[32];  // shortest text that reads back as the same double
  out.append(frame_time, std::to_chars(frame_time, frame_time + sizeof(frame_time), motion.frame_time_s).ptr);
  out += '\n';
  out.reserve(out.size() + motion.values.size() * 10);
  for (int f = 0; f < motion.num_frames; ++f) {
    const double* values = motion.frame(f);
    for (int c = 0; c < motion.num_channels; ++c) {
      if (c) out += ' ';
      AppendNumber(out, values[c]);
    }
    out += '\n';
  }
  return out;
}

void WriteBvh(const std::string& path, const Skeleton& skeleton, const Motion& motion) {
  const std::string text = FormatBvh(skeleton, motion);
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path, "cannot open for writing");
  out << text;
  out.close();
  if (!out) throw InputError(path, "write failed");
}

namespace {

// `bvh` without the position channels of the joints marked in `drop`, with `offsets` as the
// joints' OFFSETs.
Bvh WithoutPositions(const Bvh& bvh, const std::vector<bool>& drop,
                     const std::vector<Eigen::Vector3d>& offsets) {
  const Skeleton& s = bvh.skeleton;
  const Motion& m = bvh.motion;
  RawSkeleton raw = s.WithOffsets(offsets).ToRaw();
  std::vector<int> kept;  // old channel indices kept, in new order
  std::function<void(RawJoint&, int&)> strip = [&](RawJoint& joint, int& j) {
    const int index = j++;
    if (drop[index]) {
      std::vector<ChannelType> rotations;
      for (ChannelType t : joint.channels) {
        if (!IsPosition(t)) rotations.push_back(t);
      }
      joint.channels = rotations;
    }
    const JointChannels& layout = s.channels(index);
    for (int c = 0; c < layout.count; ++c) {
      if (!drop[index] || !IsPosition(s.channel_types(index)[c])) kept.push_back(layout.first + c);
    }
    for (RawJoint& child : joint.children) strip(child, j);
  };
  int counter = 0;
  strip(raw.root, counter);

  Bvh out;
  out.skeleton = Skeleton::Build(raw);
  out.motion.frame_time_s = m.frame_time_s;
  out.motion.num_frames = m.num_frames;
  out.motion.num_channels = static_cast<int>(kept.size());
  out.motion.values.resize(static_cast<size_t>(m.num_frames) * kept.size());
  for (int f = 0; f < m.num_frames; ++f) {
    for (size_t c = 0; c < kept.size(); ++c) out.motion.frame(f)[c] = m.frame(f)[kept[c]];
  }
  return out;
}

}  // namespace

Bvh RotationsOnly(const Bvh& bvh) {
  const Skeleton& s = bvh.skeleton;
  const Motion& m = bvh.motion;
  std::vector<bool> drop(s.num_joints(), false);
  std::vector<Eigen::Vector3d> offsets(s.num_joints());
  for (int j = 0; j < s.num_joints(); ++j) {
    offsets[j] = s.offset(j);
    const JointChannels& layout = s.channels(j);
    if (j == 0 || !layout.has_position()) continue;
    bool constant = true;
    for (int f = 1; f < m.num_frames && constant; ++f) {
      for (int a = 0; a < 3; ++a) {
        if (std::abs(m.frame(f)[layout.position[a]] - m.frame(0)[layout.position[a]]) > 1e-9) constant = false;
      }
    }
    if (!constant) continue;
    drop[j] = true;
    if (m.num_frames > 0) {
      for (int a = 0; a < 3; ++a) offsets[j][a] = m.frame(0)[layout.position[a]];
    }
  }
  return WithoutPositions(bvh, drop, offsets);
}

Bvh WithoutOffsetPositions(const Bvh& bvh) {
  const Skeleton& s = bvh.skeleton;
  const Motion& m = bvh.motion;
  if (m.num_frames == 0) return bvh;
  constexpr double kTolerance = 1e-4;  // file units; exporters print both in ~6 digits
  std::vector<bool> drop(s.num_joints(), false);
  std::vector<Eigen::Vector3d> offsets(s.num_joints());
  bool any = false;
  for (int j = 0; j < s.num_joints(); ++j) {
    offsets[j] = s.offset(j);
    const JointChannels& layout = s.channels(j);
    if (j == 0 || layout.count == 0) continue;
    if (!layout.has_position()) return bvh;  // not a file with positions on every joint
    bool at_offset = true;
    for (int f = 0; f < m.num_frames && at_offset; ++f) {
      for (int a = 0; a < 3; ++a) {
        if (!(std::abs(m.frame(f)[layout.position[a]] - offsets[j][a]) <= kTolerance)) at_offset = false;
      }
    }
    drop[j] = at_offset;
    any = any || at_offset;
  }
  return any ? WithoutPositions(bvh, drop, offsets) : bvh;
}

}  // namespace mocap
