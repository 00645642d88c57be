// Calibration files of a camera rig: reading Pose2Sim / anipose TOML and OpenCV FileStorage
// (YAML, XML or JSON), writing Pose2Sim TOML and OpenCV FileStorage.
//
// TOML (Pose2Sim Calib.toml, anipose calibration.toml): one table per camera, e.g.
//   [cam_01]
//   name = "cam_01"
//   size = [ 1920.0, 1080.0]
//   matrix = [ [ fx, 0.0, cx], [ 0.0, fy, cy], [ 0.0, 0.0, 1.0]]
//   distortions = [ k1, k2, p1, p2]         # or 5 values (k1, k2, p1, p2, k3)
//   rotation = [ r1, r2, r3]                # Rodrigues of cam_from_world (also [[r1], [r2], [r3]])
//   translation = [ t1, t2, t3]             # cam_from_world, in the file's unit
//   fisheye = false                         # optional
// Tables that hold none of these keys ([metadata]) are skipped. Cameras keep the order in
// which their tables appear in the file (so cam_10 stays after cam_9, whatever a sorted
// table would say); a camera without `name` takes its table's key.
//
// OpenCV FileStorage, two layouts:
//  - EasyMocap (intri.yml / extri.yml, or both in one file): `names` lists the cameras, then
//    K_<name> (3x3), dist_<name> or D_<name> (4 or 5), optional H_<name> and W_<name> (image
//    size; when absent the size is estimated as twice the principal point, as Pose2Sim's
//    converter does), R_<name> (Rodrigues 3x1) or Rot_<name> (3x3), T_<name> (3x1). Reading
//    intri.yml without extrinsics takes them from extri.yml beside it (and the reverse).
//  - OpenCV's calibration sample output (one camera): image_width, image_height,
//    camera_matrix, distortion_coefficients, optional camera_name and fisheye_model; the
//    camera sits at the world origin (identity extrinsics).
//
// Units: metres inside. Translations in files are taken to be in metres unless the caller
// says otherwise (CalibrationOptions::file_unit_m: 0.001 for millimetres, the usual unit of
// anipose boards measured in mm).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "capture/camera.h"

namespace mocap {

struct Rig {
  std::vector<Camera> cameras;

  int size() const { return static_cast<int>(cameras.size()); }
  // Index of the camera named `name`, or -1.
  int Find(std::string_view name) const;
  std::vector<std::string> Names() const;
};

enum class CalibrationFormat { kToml, kOpenCv };

struct CalibrationOptions {
  double file_unit_m = 1.0;  // metres per length unit of the file's translations
};

// Metres per unit for "m", "cm", "mm"; throws InputError (source "units") otherwise.
double LengthUnitFromName(std::string_view name);

// By extension: .toml -> kToml; .yml, .yaml, .xml, .json -> kOpenCv. Throws InputError
// naming the path for any other extension.
CalibrationFormat CalibrationFormatFromPath(const std::string& path);

// Parses TOML calibration text. Throws InputError "source:line: camera 'NAME': FIELD: ..."
// for a missing or malformed field (missing matrix, a 2x3 matrix, NaN, a negative focal
// length, ...), a duplicate camera name, or a file without cameras.
Rig ParseTomlCalibration(std::string_view text, const std::string& source,
                         const CalibrationOptions& options = {});
// Reads an OpenCV FileStorage file (either layout above); errors name the file, camera, field.
Rig ReadOpenCvCalibration(const std::string& path, const CalibrationOptions& options = {});
// Reads either format, by extension.
Rig ReadCalibration(const std::string& path, const CalibrationOptions& options = {});

// Pose2Sim TOML text, translations divided by `file_unit_m`. Numbers are written in their
// shortest exact form, so writing and reading again gives the same doubles.
std::string FormatPose2SimToml(const Rig& rig, double file_unit_m = 1.0);
// Writes either format, by extension (OpenCV: the EasyMocap layout, intrinsics, image size
// and extrinsics in one file). Throws InputError naming the path when it cannot.
void WriteCalibration(const std::string& path, const Rig& rig,
                      const CalibrationOptions& options = {});

}  // namespace mocap
