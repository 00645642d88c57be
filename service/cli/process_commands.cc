// mocap process: a take recorded by real detectors (OpenPose JSON folders + a calibration),
// offline, through the daemon's stages: triangulation, bone lengths fitted to the performer,
// IK, the temporal filter (the bundled model by default); out as BVH and per-frame keypoints.
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/openpose_json.h"
#include "capture/triangulation.h"
#include "denoise/filters.h"
#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/ik_solver.h"
#include "ik/input_error.h"
#include "ik/keypoint_map.h"
#include "service/cli/commands.h"
#include "service/cli/progress.h"
#include "service/config.h"
#include "service/data_paths.h"
#include "service/pipeline/pose_filter.h"

namespace mocap::cli {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct ProcessArgs {
  std::string calib, openpose, layout = "HALPE_26", skeleton, map, model;
  // Measured on synthetic takes (docs/mocapd.md): the bundled model and the tuned filters,
  // made for the paper's 10-degree noise, smooth a take's IK output more than it needs; the
  // skeleton fit alone is the most accurate, so it is the default.
  std::string filter = "none";
  std::string world_up = "auto", calib_units = "m";
  double fps = 30;
  double twist_prior = 1e-3;
  int lookahead = 4;
  std::string out_bvh, out_points;
};

// Which world axis is up, from the triangulated torso: the mean direction from the ankles'
// (else the hips') midpoint to the shoulders' midpoint, snapped to the nearest signed axis.
Eigen::Vector3d EstimateUp(const KeypointLayout& layout,
                           const std::vector<std::vector<Eigen::Vector3d>>& points) {
  auto index = [&](const char* name) { return layout.Find(name); };
  const int ls = index("left_shoulder"), rs = index("right_shoulder");
  int la = index("left_ankle"), ra = index("right_ankle");
  if (la < 0 || ra < 0) la = index("left_hip"), ra = index("right_hip");
  if (ls < 0 || rs < 0 || la < 0 || ra < 0)
    throw InputError("--world-up", "layout " + layout.name +
                                       " has no shoulders and ankles: give --world-up y or z");
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const std::vector<Eigen::Vector3d>& frame : points) {
    const Eigen::Vector3d up = 0.5 * (frame[ls] + frame[rs]) - 0.5 * (frame[la] + frame[ra]);
    if (up.allFinite() && up.norm() > 0.2) sum += up.normalized();
  }
  if (sum.norm() == 0)
    throw InputError("--world-up", "no frame shows the shoulders and the ankles: give --world-up");
  Eigen::Index axis;
  sum.cwiseAbs().maxCoeff(&axis);
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  up[axis] = sum[axis] > 0 ? 1 : -1;
  return up;
}

const char* AxisName(const Eigen::Vector3d& up) {
  static const char* names[] = {"-x", "x", "-y", "y", "-z", "z"};
  for (int a = 0; a < 3; ++a)
    if (up[a] != 0) return names[2 * a + (up[a] > 0)];
  return "?";
}

// Frames per second since `start`, for the progress line.
double Rate(int done, std::chrono::steady_clock::time_point start) {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s > 0 ? done / s : 0;
}

nlohmann::json PointsJson(const std::vector<Eigen::Vector3d>& points) {
  nlohmann::json out = nlohmann::json::array();
  for (const Eigen::Vector3d& p : points) {
    if (p.allFinite())
      out.push_back({p.x(), p.y(), p.z()});
    else
      out.push_back(nullptr);
  }
  return out;
}

void RunProcess(const ProcessArgs& a) {
  // Inputs: calibration, detections, skeleton and keypoint map.
  CalibrationOptions calibration_options;
  calibration_options.file_unit_m = LengthUnitFromName(a.calib_units);
  const Rig rig = ReadCalibration(a.calib, calibration_options);
  const KeypointLayout* layout = FindKeypointLayout(a.layout);
  if (!layout)
    throw InputError("--layout", "unknown layout '" + a.layout + "' (" + KnownKeypointLayouts() + ")");
  const OpenPoseFolders folders(a.openpose, rig, *layout);
  if (folders.frame_numbers().empty()) throw InputError(a.openpose, "no keypoint files");
  std::string skeleton_path = a.skeleton;
  if (skeleton_path.empty()) skeleton_path = BundledDataDir() + "/clips/walk_normal.bvh";
  const Bvh skeleton_file = WithoutOffsetPositions(ReadBvh(skeleton_path));
  std::string map_path = a.map;
  if (map_path.empty()) {
    std::string lower;
    for (char c : layout->name)
      if (c != '_') lower += static_cast<char>(std::tolower(c));
    map_path = BundledDataDir() + "/keypoint_maps/bandai_namco_" + lower + ".yaml";
  }
  const KeypointMap map = LoadKeypointMap(map_path, skeleton_file.skeleton);
  if (map.layout != layout)
    throw InputError(map_path, "keypoint map is for " + map.layout->name + ", the take is " +
                                   layout->name + " (--layout)");

  // 1. Triangulation, every frame number from the first to the last (a missing one is a gap).
  const int64_t first = folders.frame_numbers().front(), last = folders.frame_numbers().back();
  const int num_frames = static_cast<int>(last - first + 1);
  const int num_keypoints = layout->size();
  Triangulator triangulator(rig, *layout);
  FrameSet set;
  set.views.resize(rig.size());
  set.present.assign(rig.size(), 0);
  KeypointFrame3D points3d;
  std::vector<std::vector<Eigen::Vector3d>> triangulated(num_frames);
  std::vector<std::vector<double>> weights(num_frames);
  ProgressBar progress;
  auto start = std::chrono::steady_clock::now();
  for (int f = 0; f < num_frames; ++f) {
    set.frame_number = first + f;
    set.num_present = 0;
    for (int c = 0; c < rig.size(); ++c) {
      set.present[c] = folders.Read(c, set.frame_number, &set.views[c]);
      set.num_present += set.present[c];
    }
    triangulated[f].assign(num_keypoints, Eigen::Vector3d::Constant(kNaN));
    weights[f].assign(num_keypoints, 0.0);
    if (set.num_present >= 2) {
      triangulator.Triangulate(set, &points3d);
      for (int k = 0; k < num_keypoints; ++k) {
        if (!points3d.keypoints[k].valid()) continue;
        triangulated[f][k] = points3d.keypoints[k].position_m;
        weights[f][k] = points3d.keypoints[k].confidence;
      }
    }
    progress.Update(f + 1, num_frames, Rate(f + 1, start), "frames/s", -1, "triangulate");
  }
  progress.Clear();

  // 2. The skeleton's world is Y up: solve in a frame where the calibration's up is +Y.
  Eigen::Vector3d up;
  if (a.world_up == "auto")
    up = EstimateUp(*layout, triangulated);
  else
    up = a.world_up == "z" ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
  const Eigen::Matrix3d yup_from_world =
      Eigen::Quaterniond::FromTwoVectors(up, Eigen::Vector3d::UnitY()).toRotationMatrix();
  std::vector<Eigen::Vector3d> flat_points(static_cast<size_t>(num_frames) * num_keypoints);
  std::vector<double> flat_weights(flat_points.size());
  for (int f = 0; f < num_frames; ++f) {
    for (int k = 0; k < num_keypoints; ++k) {
      flat_points[f * num_keypoints + k] = yup_from_world * triangulated[f][k];
      flat_weights[f * num_keypoints + k] = weights[f][k];
    }
  }

  // 3. Bone lengths of this performer, then IK frame by frame from the file's rest pose.
  IkOptions ik_options;
  ik_options.twist_prior_weight = a.twist_prior;
  IkSolver solver(skeleton_file.skeleton, map, ik_options);
  if (skeleton_file.motion.num_frames > 0)
    solver.SetReferenceChannels(Span<const double>(skeleton_file.motion.frame(0),
                                                   skeleton_file.skeleton.num_channels()));
  BoneScaleOptions scale_options;
  scale_options.max_frames = 120;
  const BoneScaleResult scales = solver.CalibrateBoneScales(flat_points, flat_weights, scale_options);
  if (scales.status != IkStatus::kOk)
    std::fprintf(stderr, "process: too few frames track to fit bone lengths; using the skeleton's own\n");
  const Skeleton skeleton = solver.ScaledSkeleton();
  const int num_channels = skeleton.num_channels();
  std::vector<double> solved(static_cast<size_t>(num_frames) * num_channels);
  std::vector<uint8_t> solved_ok(num_frames, 0);
  int ik_failures = 0;
  start = std::chrono::steady_clock::now();

  for (int f = 0; f < num_frames; ++f) {
    const IkResult r = solver.Solve(
        Span<const Eigen::Vector3d>(flat_points.data() + f * num_keypoints, num_keypoints),
        Span<const double>(flat_weights.data() + f * num_keypoints, num_keypoints),
        Span<double>(solved.data() + static_cast<size_t>(f) * num_channels, num_channels));
    solved_ok[f] = r.status == IkStatus::kOk;
    ik_failures += !solved_ok[f];
    progress.Update(f + 1, num_frames, Rate(f + 1, start), "frames/s", -1, "ik");
  }
  progress.Clear();

  // 4. The temporal filter. A model runs at the rate it was trained at: a take at k times
  // that rate is k interleaved streams at the model's rate (frames p, p + k, ...).
  FilterConfig filter;
  filter.kind = a.filter;
  filter.model = a.model.empty() ? BundledModelsDir() + "/default.pt" : a.model;
  filter.lookahead = a.lookahead;
  int streams = 1;
  double stream_fps = a.fps;
  if (filter.kind == "model") {
    const double model_fps = 30.0;
    const double ratio = a.fps / model_fps;
    if (std::fabs(ratio - std::round(ratio)) > 1e-3 || ratio < 1)
      throw InputError("--fps", "the model runs at 30 fps and a " + std::to_string(a.fps) +
                                    " fps take is not a whole multiple of it: use --filter");
    streams = static_cast<int>(std::lround(ratio));
    stream_fps = model_fps;
  }
  std::vector<double> filtered(solved.size());
  std::vector<uint8_t> filtered_ok(num_frames, 0);
  std::vector<double> out(num_channels);
  for (int p = 0; p < streams; ++p) {
    PoseFilter pose_filter(filter, skeleton, stream_fps);
    auto take = [&](int64_t index, bool valid) {
      const int f = p + static_cast<int>(index) * streams;
      std::copy(out.begin(), out.end(), filtered.begin() + static_cast<size_t>(f) * num_channels);
      filtered_ok[f] = valid;
    };
    bool valid;
    int64_t index;
    for (int f = p; f < num_frames; f += streams) {
      if (pose_filter.Push(solved.data() + static_cast<size_t>(f) * num_channels, solved_ok[f],
                           /*reset=*/false, out.data(), &valid, &index))
        take(index, valid);
    }
    while (pose_filter.Flush(out.data(), &valid, &index)) take(index, valid);
  }

  // 5. Outputs: the BVH (Y up, the skeleton's units), and per frame the triangulated and the
  // fitted keypoints in the calibration's world.
  Motion motion;
  motion.frame_time_s = 1.0 / a.fps;
  motion.num_frames = num_frames;
  motion.num_channels = num_channels;
  motion.values = filtered;
  WriteBvh(a.out_bvh, skeleton, motion);

  nlohmann::json frames = nlohmann::json::array();
  WorldPose world;
  std::vector<Eigen::Vector3d> fitted;
  bool tracking = false;
  int fitted_frames = 0;
  for (int f = 0; f < num_frames; ++f) {
    tracking = tracking || solved_ok[f];
    std::vector<Eigen::Vector3d> fitted_world(num_keypoints, Eigen::Vector3d::Constant(kNaN));
    if (tracking) {  // held through IK failures once tracking started
      ForwardKinematics(skeleton, filtered.data() + static_cast<size_t>(f) * num_channels, &world);
      KeypointsFromPose(map, world, &fitted);
      for (int k = 0; k < num_keypoints; ++k) fitted_world[k] = yup_from_world.transpose() * fitted[k];
      ++fitted_frames;
    }
    frames.push_back({{"frame", first + f},
                      {"triangulated_m", PointsJson(triangulated[f])},
                      {"fitted_m", PointsJson(fitted_world)}});
  }
  nlohmann::json doc = {{"fps", a.fps}, {"layout", layout->name}, {"frames", std::move(frames)}};
  std::ofstream file(a.out_points);
  if (!file) throw InputError(a.out_points, "cannot write");
  file << doc.dump() << "\n";
  if (!file) throw InputError(a.out_points, "write failed");

  double scale_min = 1, scale_max = 1;
  for (double s : scales.bone_scale) scale_min = std::min(scale_min, s), scale_max = std::max(scale_max, s);
  std::printf(
      "process: %d frames (%lld..%lld) of %d cameras at %g fps; world up %s; bone scales %.2f..%.2f "
      "(fit RMS %.1f mm over %d frames); IK failed on %d frames; filter %s, lookahead %d%s; "
      "fitted keypoints on %d frames\n",
      num_frames, static_cast<long long>(first), static_cast<long long>(last), rig.size(), a.fps,
      AxisName(up), scale_min, scale_max, 1000 * scales.rms_error_m, scales.frames_used, ik_failures,
      filter.kind.c_str(), a.lookahead,
      streams > 1 ? (" (" + std::to_string(streams) + " interleaved 30 fps streams)").c_str() : "",
      fitted_frames);
  std::printf("wrote %s and %s\n", a.out_bvh.c_str(), a.out_points.c_str());
}

}  // namespace

void AddProcessCommands(CLI::App& app) {
  auto args = std::make_shared<ProcessArgs>();
  CLI::App* process = app.add_subcommand(
      "process",
      "Process a recorded take offline through the daemon's stages: OpenPose JSON folders (one "
      "<camera>_json folder per calibration camera) -> triangulation -> bone lengths fitted to the "
      "performer -> IK -> optionally a temporal filter (--filter model: the bundled denoiser). Writes "
      "the skeleton as BVH "
      "(Y up, the skeleton's units) and, per frame, the triangulated and the fitted keypoints in the "
      "calibration's world (metres; null where missing)");
  process->add_option("--calib", args->calib, "calibration (Pose2Sim/anipose TOML, OpenCV YAML)")
      ->required();
  process->add_option("--calib-units", args->calib_units, "length unit of the calibration file")
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  process->add_option("--openpose", args->openpose, "folder of <camera>_json folders")->required();
  process->add_option("--layout", args->layout, "keypoint layout of the detector")
      ->capture_default_str();
  process->add_option("--fps", args->fps, "the take's frame rate")->capture_default_str();
  process
      ->add_option("--lookahead", args->lookahead,
                   "frames of lookahead of the filter (at the model's 30 fps for the model)")
      ->capture_default_str();
  process
      ->add_option("--filter", args->filter,
                   "temporal filter after the fit: none (the fit alone, most accurate on the takes "
                   "measured), model (the bundled denoiser, or --model), one_euro, butterworth, "
                   "savgol, gaussian (tuned for 10-degree noise)")
      ->capture_default_str();
  process->add_option("--model", args->model, "denoiser model (default: the bundled one)");
  process->add_option("--skeleton", args->skeleton,
                      "BVH skeleton to fit (default: the bundled one; its first frame is the rest pose)");
  process->add_option("--map", args->map,
                      "keypoint map (default: the bundled map for --layout)");
  process
      ->add_option("--twist-prior", args->twist_prior,
                   "IK: pull of each bone's free twist toward the skeleton's rest pose (m^2/rad^2)")
      ->capture_default_str();
  process->add_option("--world-up", args->world_up,
                      "the calibration world's up axis: y, z, or auto (from the performer)")
      ->check(CLI::IsMember({"auto", "y", "z"}))
      ->capture_default_str();
  process->add_option("--out-bvh", args->out_bvh, "BVH file to write")->required();
  process->add_option("--out-points", args->out_points, "JSON file of keypoints to write")->required();
  process->callback([args] {
    if (args->filter != "model" && !ParseFilterKind(args->filter))
      throw InputError("--filter", "unknown filter '" + args->filter + "'");
    if (args->fps <= 0) throw InputError("--fps", "must be positive");
    RunProcess(*args);
  });
}

}  // namespace mocap::cli
