// mocap calib info | convert
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "capture/calibration.h"
#include "service/cli/commands.h"

namespace mocap::cli {
namespace {

const char* const kUnitsHelp =
    "length unit of the file's translations: m (Pose2Sim, EasyMocap), cm or mm "
    "(anipose boards measured in mm)";

std::string Number(double v) {
  std::ostringstream out;
  out.precision(10);
  out << v;
  return out.str();
}

// Camera centres hundreds of "metres" out: the file is almost certainly in millimetres.
void WarnIfMillimetres(const std::string& path, const Rig& rig, double file_unit_m) {
  if (file_unit_m != 1.0) return;
  for (const Camera& c : rig.cameras) {
    if (c.Centre().norm() < 100.0) return;
  }
  std::fflush(stdout);
  std::fprintf(stderr,
               "note: %s: every camera is over 100 m from the origin; if the file is in "
               "millimetres (anipose boards measured in mm), pass --units mm\n",
               path.c_str());
}

void PrintText(const std::string& path, const Rig& rig) {
  std::printf("%s: %d cameras\n", path.c_str(), rig.size());
  for (const Camera& c : rig.cameras) {
    std::string dist;
    for (int i = 0; i < c.num_distortion; ++i) dist += (i ? ", " : "") + Number(c.distortion[i]);
    const Eigen::Vector3d p = c.Centre();
    std::printf(
        "  %s: %dx%d px, f (%s, %s) px, c (%s, %s) px, %s [%s], centre (%.4f, %.4f, %.4f) m\n",
        c.name.c_str(), c.width, c.height, Number(c.fx).c_str(), Number(c.fy).c_str(),
        Number(c.cx).c_str(), Number(c.cy).c_str(), c.fisheye ? "fisheye" : "distortion",
        dist.c_str(), p.x(), p.y(), p.z());
  }
}

void PrintJson(const Rig& rig) {
  nlohmann::ordered_json cameras = nlohmann::ordered_json::array();
  for (const Camera& c : rig.cameras) {
    nlohmann::ordered_json cam;
    cam["name"] = c.name;
    cam["size"] = {c.width, c.height};
    cam["fx"] = c.fx;
    cam["fy"] = c.fy;
    cam["cx"] = c.cx;
    cam["cy"] = c.cy;
    cam["dist"] =
        std::vector<double>(c.distortion.begin(), c.distortion.begin() + c.num_distortion);
    const Eigen::Vector3d p = c.Centre();
    cam["position_m"] = {p.x(), p.y(), p.z()};
    cameras.push_back(cam);
  }
  nlohmann::ordered_json root;
  root["cameras"] = cameras;
  std::printf("%s\n", root.dump(2).c_str());
}

}  // namespace

void AddCalibCommands(CLI::App& app) {
  CLI::App* calib = app.add_subcommand("calib", "Inspect and convert camera calibration files");
  calib->require_subcommand(1);

  struct InfoArgs {
    std::string file;
    bool json = false;
    std::string units = "m";
  };
  auto info_args = std::make_shared<InfoArgs>();
  CLI::App* info = calib->add_subcommand(
      "info",
      "Per camera: name, image size, focal lengths, principal point, distortion, camera centre in "
      "world metres. Reads Pose2Sim/anipose TOML (.toml) and OpenCV FileStorage (.yml, .yaml, "
      ".xml, "
      ".json: EasyMocap intri/extri or OpenCV's calibration sample). A bad file prints "
      "FILE:LINE: camera 'NAME': FIELD: problem and makes the exit status 1.");
  info->add_option("file", info_args->file, "calibration file")->required();
  info->add_flag("--json", info_args->json,
                 "print {\"cameras\": [{\"name\", \"size\": [w, h], \"fx\", \"fy\", \"cx\", "
                 "\"cy\", \"dist\": [...], "
                 "\"position_m\": [x, y, z]}]}");
  info->add_option("--units", info_args->units, kUnitsHelp)
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  info->callback([info_args] {
    CalibrationOptions options;
    options.file_unit_m = LengthUnitFromName(info_args->units);
    const Rig rig = ReadCalibration(info_args->file, options);
    WarnIfMillimetres(info_args->file, rig, options.file_unit_m);
    if (info_args->json) {
      PrintJson(rig);
    } else {
      PrintText(info_args->file, rig);
    }
  });

  struct ConvertArgs {
    std::string in, out;
    std::string in_units = "m", out_units = "m";
  };
  auto convert_args = std::make_shared<ConvertArgs>();
  CLI::App* convert = calib->add_subcommand(
      "convert",
      "Convert between calibration formats, chosen by extension: .toml writes Pose2Sim TOML, "
      ".yml/.yaml/.xml/.json write OpenCV FileStorage in EasyMocap's layout (intrinsics, image "
      "size "
      "and extrinsics in one file)");
  convert->add_option("in", convert_args->in, "input calibration")->required();
  convert->add_option("out", convert_args->out, "output calibration")->required();
  convert->add_option("--in-units", convert_args->in_units, std::string("input: ") + kUnitsHelp)
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  convert->add_option("--out-units", convert_args->out_units, "unit of the written translations")
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  convert->callback([convert_args] {
    CalibrationOptions in, out;
    in.file_unit_m = LengthUnitFromName(convert_args->in_units);
    out.file_unit_m = LengthUnitFromName(convert_args->out_units);
    const Rig rig = ReadCalibration(convert_args->in, in);
    WarnIfMillimetres(convert_args->in, rig, in.file_unit_m);
    WriteCalibration(convert_args->out, rig, out);
    std::printf("%s: %d cameras\n", convert_args->out.c_str(), rig.size());
  });
}

}  // namespace mocap::cli
