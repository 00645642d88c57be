// BVH motion files: reading (any hierarchy, any channel order) and writing.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "ik/skeleton.h"

namespace mocap {

// Channel values of every frame, row-major: frame f's channels start at f * num_channels,
// in the skeleton's channel order. Rotation channels in degrees, positions in file units.
struct Motion {
  double frame_time_s = 1.0 / 30.0;
  int num_frames = 0;
  int num_channels = 0;
  std::vector<double> values;

  double fps() const { return 1.0 / frame_time_s; }
  double duration_s() const { return num_frames * frame_time_s; }
  double* frame(int f) { return values.data() + static_cast<size_t>(f) * num_channels; }
  const double* frame(int f) const { return values.data() + static_cast<size_t>(f) * num_channels; }
};

struct Bvh {
  Skeleton skeleton;
  Motion motion;
};

// Parses BVH text. Throws InputError "source:line: message" on malformed input: unknown
// keyword, unbalanced braces, a CHANNELS count that does not match its names, a frame line
// with the wrong number of values, a missing Frames or Frame Time, a non-numeric or
// non-finite value, a file that ends early. Accepts tabs, CRLF and trailing blanks. A file
// with no frames is a skeleton: use the Clip variants where the motion is used.
Bvh ParseBvh(std::string_view text, const std::string& source);
// Reads a file; errors name the path.
Bvh ReadBvh(const std::string& path);
// As ParseBvh and ReadBvh, for a clip that is played, trained on, evaluated or read a pose
// from: also refuses 'Frames: 0', naming the source and the line, and binds as the skeleton it
// means (WithoutOffsetPositions).
Bvh ParseBvhClip(std::string_view text, const std::string& source);
Bvh ReadBvhClip(const std::string& path);

// BVH text for a skeleton and its motion (tab-indented, as Blender writes and reads it).
// Values keep 6 decimals, so a read -> write -> read round trip agrees within 1e-6.
std::string FormatBvh(const Skeleton& skeleton, const Motion& motion);
// Throws InputError naming the path when it cannot be written.
void WriteBvh(const std::string& path, const Skeleton& skeleton, const Motion& motion);

// The paper's layout: position channels below the root are dropped wherever they carry
// nothing but a constant (the joint's offset, in real files); the constant becomes the
// joint's OFFSET, so the motion is unchanged. Position channels that move are kept (e.g.
// Hips under a static joint_Root).
Bvh RotationsOnly(const Bvh& bvh);

// Some exporters write position channels on every joint, holding the joint's OFFSET: the
// same skeleton as one without them. For a file with position channels on every joint below
// the root (and at least one frame), the same clip without those that hold their joint's
// OFFSET on every frame (within 1e-4 file units); any other file as it is. Unlike
// RotationsOnly, a file in the usual layout (positions on the root, or on a root and its
// child, only) is never changed, whatever its motion: a model or rest pose in that layout
// binds to both.
Bvh WithoutOffsetPositions(const Bvh& bvh);

// Reads `path` into a string; throws InputError naming the path when it cannot.
std::string ReadFileText(const std::string& path);

}  // namespace mocap
