#include "ik/ik_solver.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "ik/ik_cost.h"
#include "ik/input_error.h"
#include "ik/median.h"
#include "ik/rigid_fit.h"

namespace mocap {

using internal::ChainLayout;
using internal::ChainLink;
using internal::ChainState;
using internal::ExpSo3;
using internal::KeypointCost;
using internal::RotationPrior;
using internal::ScalePrior;
using internal::TwistPrior;
using internal::WeightedRobustLoss;

namespace {

void Require(bool ok, const std::string& source, const std::string& message) {
  if (!ok) throw InputError(source, message);
}

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

WeightedRobustLoss::Kernel KernelOf(IkOptions::Loss loss) {
  switch (loss) {
    case IkOptions::Loss::kSquared:
      return WeightedRobustLoss::Kernel::kSquared;
    case IkOptions::Loss::kHuber:
      return WeightedRobustLoss::Kernel::kHuber;
    case IkOptions::Loss::kCauchy:
      return WeightedRobustLoss::Kernel::kCauchy;
  }
  return WeightedRobustLoss::Kernel::kHuber;
}

// The name with its side marker removed ("UpperArm_L" -> "UpperArm_"), so mirrored bones
// share a key; the name itself when it has none.
std::string SymmetricKey(const std::string& name) {
  static const char* const kSuffixes[] = {"_L", "_R", ".L", ".R", "_l", "_r", "Left", "Right"};
  static const char* const kPrefixes[] = {"Left", "Right", "left_", "right_", "L_", "R_"};
  for (const char* s : kSuffixes) {
    const std::string suffix(s);
    if (name.size() > suffix.size() &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      return name.substr(0, name.size() - suffix.size()) + "<side>";
  }
  for (const char* p : kPrefixes) {
    const std::string prefix(p);
    if (name.size() > prefix.size() && name.compare(0, prefix.size(), prefix) == 0)
      return "<side>" + name.substr(prefix.size());
  }
  return name;
}

// What a cost's parameter block stands for.
struct BlockRef {
  enum Kind { kRootTranslation, kRotation, kScale } kind;
  int index;  // joint (kRotation) or scale group (kScale)
};

}  // namespace

void IkOptions::Check() const {
  const std::string src = "ik options";
  Require(std::isfinite(robust_scale_m) && robust_scale_m > 0, src,
          "robust_scale_m must be positive");
  Require(std::isfinite(prior_weight) && prior_weight >= 0, src, "prior_weight must be >= 0");
  Require(max_iterations >= 1, src, "max_iterations must be >= 1");
  Require(init_max_iterations >= 1, src, "init_max_iterations must be >= 1");
  Require(std::isfinite(twist_prior_weight) && twist_prior_weight >= 0, src,
          "twist_prior_weight must be >= 0");
  Require(std::isfinite(init_prior_factor) && init_prior_factor >= 0, src,
          "init_prior_factor must be >= 0");
  Require(function_tolerance > 0 && parameter_tolerance > 0, src, "tolerances must be positive");
  Require(min_keypoints >= 1, src, "min_keypoints must be >= 1");
  Require(partial_min_keypoints >= 0 && partial_min_keypoints <= min_keypoints, src,
          "partial_min_keypoints must be 0 (off) or between 1 and min_keypoints");
  Require(std::isfinite(max_rms_error_m) && max_rms_error_m > 0, src,
          "max_rms_error_m must be positive");
  Require(std::isfinite(outlier_m) && outlier_m >= 0, src,
          "outlier_m must be 0 (off) or positive");
}

void BoneScaleOptions::Check() const {
  const std::string src = "calibration options";
  Require(max_frames >= 3, src, "max_frames must be >= 3");
  Require(std::isfinite(scale_prior_weight) && scale_prior_weight >= 0, src,
          "scale_prior_weight must be >= 0");
  Require(std::isfinite(pose_prior_weight) && pose_prior_weight >= 0, src,
          "pose_prior_weight must be >= 0");
  Require(min_scale > 0 && min_scale < 1 && max_scale > 1 && std::isfinite(max_scale), src,
          "need 0 < min_scale < 1 < max_scale");
  Require(max_iterations >= 1, src, "max_iterations must be >= 1");
}

const char* IkStatusName(IkStatus status) {
  switch (status) {
    case IkStatus::kOk:
      return "ok";
    case IkStatus::kTooFewKeypoints:
      return "too few keypoints";
    case IkStatus::kInvalidInput:
      return "invalid input";
    case IkStatus::kNoConvergence:
      return "no convergence";
    case IkStatus::kPartial:
      return "partial";
  }
  return "?";
}

struct IkSolver::Impl {
  Skeleton skeleton;
  KeypointMap map;
  IkOptions options;
  int num_joints = 0;
  int num_keypoints = 0;
  int root = 0;

  // Structure, fixed at construction.
  std::vector<int> solved_joints;  // joints with a rotation increment, parents first
  std::vector<bool> solved;        // per joint
  std::vector<bool> below_root;    // per joint: the root or one of its descendants
  std::vector<int> scale_group;    // per joint, -1: its length is not fitted
  int num_scale_groups = 0;
  std::vector<std::vector<int>> guides;    // per joint: keypoints that orient it on initialisation
  std::vector<Eigen::Vector3d> offsets_m;  // per keypoint
  std::vector<double> map_weights;         // per keypoint, 0 when not usable
  int left_hip = -1, right_hip = -1, mid_hip = -1, neck = -1, left_shoulder = -1,
      right_shoulder = -1;

  // Reference pose (channels the solver does not solve) and bone scales.
  std::vector<double> reference;
  LocalPose reference_pose;
  std::vector<Eigen::Matrix3d> reference_rotation;  // per joint, of reference_pose
  std::vector<Eigen::Vector3d> unscaled_translation_m;
  std::vector<double> bone_scale;

  // Solve state: warm start, parameters, the Ceres problem that is reused every frame.
  ChainState state;
  double root_translation[3] = {0, 0, 0};
  std::vector<std::array<double, 3>> delta;  // per joint
  double prior_sqrt_weight = 0;
  double twist_sqrt_weight = 0;
  std::vector<KeypointCost*> costs;         // per keypoint (owned by problem), null if unused
  std::vector<WeightedRobustLoss*> losses;  // per keypoint (owned by problem)
  std::unique_ptr<ceres::Problem> problem;
  ceres::Solver::Options solver_options;
  ceres::Solver::Summary summary;
  // What the next solve starts from: nothing (initialise), a partial fit from the reference
  // pose with its root only moved onto the keypoints or also turned (a warm start for partial
  // fits, solved with the initialisation's weak prior; a frame with a torso initialises
  // afresh, one that can turn a moved root partially), or a tracked pose.
  enum class Start { kNone, kWeakMoved, kWeakTurned, kTracked } start = Start::kNone;

  // Output and scratch, sized once.
  LocalPose pose;
  std::vector<double> previous_channels;
  bool has_previous = false;
  std::vector<Eigen::Matrix3d> world_rotation;
  std::vector<Eigen::Vector3d> world_position;
  std::vector<Eigen::Vector3d> targets;
  std::vector<double> weights;  // effective, 0 for missing
  std::vector<Eigen::Vector3d> fit_a, fit_b;
  std::vector<double> fit_w;
  std::vector<double> joint_confidence;  // per joint, of the last solve
  // SolveWithoutOutliers: the frame's start, its keypoints' weights, their distances.
  ChainState saved_state;
  std::vector<double> saved_weights, residual, sorted_residual;

  Impl(const Skeleton& s, const KeypointMap& m, IkOptions o);
  void FindRoot();
  void FindSolvedJoints();
  void FindScaleGroups();
  void FindGuides();
  ChainLayout BuildChain(int keypoint, bool with_scales, std::vector<BlockRef>* refs) const;
  void BuildProblem();
  void SetReference(Span<const double> channels);

  void ComputeWorld(const std::vector<Eigen::Matrix3d>& rotation0,
                    const std::vector<Eigen::Vector3d>& translation_m, const double* root_t);
  Eigen::Vector3d KeypointPosition(int k) const {
    const int b = map.bindings[k].joint;
    return world_position[b] + world_rotation[b] * offsets_m[k];
  }
  double RmsError(int* used);
  void AddFitPoint(int k);
  std::optional<RigidTransform> FitTorso();
  void AddTorsoPoints();
  void StartFromReference();
  void PlaceRoot(const RigidTransform& fit);
  void AlignToGuides();
  bool Initialise();
  bool InitialisePartial();
  bool CanTurnRoot();
  void RunSolve(int max_iterations, double prior_factor, IkResult* result);
  // RunSolve; when it ends above max_rms_error_m, again from the same start without the
  // keypoints far from it (IkOptions::outlier_m), in up to three rounds. A solve that fails
  // even so keeps every keypoint for whatever is tried next.
  void SolveWithoutOutliers(int max_iterations, double prior_factor, IkResult* result);
  void UpdateJointConfidence(bool solved_pose);
  void WriteOutput(Span<double> channels_out);
  void Hold(Span<double> channels_out) const;
  // Writes the solved pose and the joint confidences of a solve that ended with `result`.
  IkResult Finish(const IkResult& result, Span<double> channels_out) {
    WriteOutput(channels_out);
    UpdateJointConfidence(IkSolved(result.status));
    return result;
  }
};

IkSolver::Impl::Impl(const Skeleton& s, const KeypointMap& m, IkOptions o)
    : skeleton(s), map(m), options(o) {
  options.Check();
  MOCAP_CHECK(map.layout != nullptr &&
              map.bindings.size() == static_cast<size_t>(map.layout->size()));
  num_joints = skeleton.num_joints();
  num_keypoints = static_cast<int>(map.bindings.size());
  for (const KeypointBinding& b : map.bindings) MOCAP_CHECK(b.joint < num_joints);
  FindRoot();

  offsets_m.resize(num_keypoints);
  map_weights.assign(num_keypoints, 0.0);
  for (int k = 0; k < num_keypoints; ++k) {
    const KeypointBinding& b = map.bindings[k];
    offsets_m[k] = b.offset * map.skeleton_unit_m;
    // A keypoint on a joint above the free root cannot move: it does not take part.
    if (b.bound() && below_root[b.joint]) map_weights[k] = b.weight;
  }
  const KeypointLayout& layout = *map.layout;
  auto usable = [&](const char* name) {
    const int k = layout.Find(name);
    return k >= 0 && map_weights[k] > 0 ? k : -1;
  };
  left_hip = usable("left_hip");
  right_hip = usable("right_hip");
  mid_hip = usable("mid_hip");
  neck = usable("neck");
  left_shoulder = usable("left_shoulder");
  right_shoulder = usable("right_shoulder");

  FindSolvedJoints();
  FindScaleGroups();
  FindGuides();

  bone_scale.assign(num_joints, 1.0);
  state.rotation0.assign(num_joints, Eigen::Matrix3d::Identity());
  state.translation_m.assign(num_joints, Eigen::Vector3d::Zero());
  delta.assign(num_joints, {0, 0, 0});
  world_rotation.resize(num_joints);
  world_position.resize(num_joints);
  targets.assign(num_keypoints, Eigen::Vector3d::Zero());
  weights.assign(num_keypoints, 0.0);
  fit_a.reserve(num_keypoints + 1);
  fit_b.reserve(num_keypoints + 1);
  fit_w.reserve(num_keypoints + 1);
  pose.Resize(num_joints);
  previous_channels.assign(skeleton.num_channels(), 0.0);
  joint_confidence.assign(num_joints, 0.0);

  std::vector<double> channels(skeleton.num_channels(), 0.0);
  for (int j = 0; j < num_joints; ++j) {
    const JointChannels& c = skeleton.channels(j);
    if (c.has_position()) {
      for (int a = 0; a < 3; ++a) channels[c.position[a]] = skeleton.offset(j)[a];
    }
  }
  SetReference(channels);
  for (int j = 0; j < num_joints; ++j)
    state.rotation0[j] = reference_pose.rotation[j].toRotationMatrix();

  // Measured on the 22-joint skeleton: DENSE_SCHUR ~2x faster than DENSE_NORMAL_CHOLESKY or
  // SPARSE_NORMAL_CHOLESKY, ~6x faster than DENSE_QR.
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.parameter_tolerance = options.parameter_tolerance;
  solver_options.gradient_tolerance = 1e-12;
  BuildProblem();
}

void IkSolver::Impl::FindRoot() {
  std::vector<int> children(num_joints, 0);
  for (int j = 1; j < num_joints; ++j) ++children[skeleton.parent(j)];
  int branch = 0;
  while (children[branch] == 1) {
    int child = branch + 1;  // depth-first: the only child follows its parent
    branch = child;
  }
  root = -1;
  for (int j = branch; j >= 0; j = skeleton.parent(j)) {
    if (skeleton.channels(j).has_position()) {
      root = j;
      break;
    }
  }
  if (root < 0) {
    throw InputError("skeleton", "no joint at or above '" + skeleton.name(branch) +
                                     "' has position channels: the IK needs a free root");
  }
  below_root.assign(num_joints, false);
  for (int j = 0; j < num_joints; ++j) below_root[j] = skeleton.IsAncestorOrSelf(root, j);
}

void IkSolver::Impl::FindSolvedJoints() {
  solved.assign(num_joints, false);
  for (int k = 0; k < num_keypoints; ++k) {
    if (map_weights[k] <= 0) continue;
    const int b = map.bindings[k].joint;
    for (int j = b; j >= 0 && below_root[j]; j = skeleton.parent(j)) {
      if (!skeleton.channels(j).has_rotation()) continue;
      if (j == b && offsets_m[k].isZero()) continue;  // a point on its joint's origin
      solved[j] = true;
    }
  }
  for (int j = 0; j < num_joints; ++j) {
    if (solved[j]) solved_joints.push_back(j);
  }
}

void IkSolver::Impl::FindScaleGroups() {
  // A bone (a joint's translation from its parent) is fitted when it moves a keypoint.
  std::vector<bool> moves(num_joints, false);
  for (int k = 0; k < num_keypoints; ++k) {
    if (map_weights[k] <= 0) continue;
    for (int j = map.bindings[k].joint; j != root; j = skeleton.parent(j)) moves[j] = true;
  }
  scale_group.assign(num_joints, -1);
  std::map<std::string, int> groups;
  for (int j = 0; j < num_joints; ++j) {
    if (!moves[j] || skeleton.offset(j).isZero()) continue;
    const std::string key = SymmetricKey(skeleton.name(j));
    auto it = groups.emplace(key, static_cast<int>(groups.size())).first;
    scale_group[j] = it->second;
  }
  num_scale_groups = static_cast<int>(groups.size());
}

void IkSolver::Impl::FindGuides() {
  // A joint is oriented toward the keypoints of its nearest descendants that carry any, and
  // toward its own keypoints that sit off its origin.
  std::vector<std::vector<int>> on_joint(num_joints);
  for (int k = 0; k < num_keypoints; ++k) {
    if (map_weights[k] > 0) on_joint[map.bindings[k].joint].push_back(k);
  }
  std::vector<std::vector<int>> children(num_joints);
  for (int j = 1; j < num_joints; ++j) children[skeleton.parent(j)].push_back(j);
  guides.assign(num_joints, {});
  for (int j : solved_joints) {
    for (int k : on_joint[j]) {
      if (!offsets_m[k].isZero()) guides[j].push_back(k);
    }
    std::vector<int> stack(children[j].rbegin(), children[j].rend());
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      if (!on_joint[c].empty()) {
        guides[j].insert(guides[j].end(), on_joint[c].begin(), on_joint[c].end());
      } else {
        stack.insert(stack.end(), children[c].rbegin(), children[c].rend());
      }
    }
  }
}

ChainLayout IkSolver::Impl::BuildChain(int keypoint, bool with_scales,
                                       std::vector<BlockRef>* refs) const {
  const int b = map.bindings[keypoint].joint;
  std::vector<int> path;
  for (int j = b; j != root; j = skeleton.parent(j)) path.push_back(j);
  path.push_back(root);
  std::reverse(path.begin(), path.end());

  ChainLayout layout;
  layout.block_sizes = {3};
  refs->assign(1, BlockRef{BlockRef::kRootTranslation, root});
  for (int j : path) {
    ChainLink link;
    link.joint = j;
    const bool matters = j != b || !offsets_m[keypoint].isZero();
    if (solved[j] && matters) {
      link.rotation_block = static_cast<int>(layout.block_sizes.size());
      layout.block_sizes.push_back(3);
      refs->push_back({BlockRef::kRotation, j});
    }
    layout.links.push_back(link);
  }
  if (with_scales) {
    std::map<int, int> block_of_group;
    for (ChainLink& link : layout.links) {
      const int g = scale_group[link.joint];
      if (link.joint == root || g < 0) continue;
      auto it = block_of_group.find(g);
      if (it == block_of_group.end()) {
        it = block_of_group.emplace(g, static_cast<int>(layout.block_sizes.size())).first;
        layout.block_sizes.push_back(1);
        refs->push_back({BlockRef::kScale, g});
      }
      link.scale_block = it->second;
    }
  }
  return layout;
}

void IkSolver::Impl::BuildProblem() {
  ceres::Problem::Options problem_options;
  problem = std::make_unique<ceres::Problem>(problem_options);
  costs.assign(num_keypoints, nullptr);
  losses.assign(num_keypoints, nullptr);
  problem->AddParameterBlock(root_translation, 3);
  for (int j : solved_joints) problem->AddParameterBlock(delta[j].data(), 3);
  std::vector<BlockRef> refs;
  std::vector<double*> blocks;
  for (int k = 0; k < num_keypoints; ++k) {
    if (map_weights[k] <= 0) continue;
    ChainLayout layout = BuildChain(k, /*with_scales=*/false, &refs);
    blocks.clear();
    for (const BlockRef& r : refs) {
      blocks.push_back(r.kind == BlockRef::kRootTranslation ? root_translation
                                                            : delta[r.index].data());
    }
    costs[k] = new KeypointCost(&state, std::move(layout), offsets_m[k]);
    losses[k] = new WeightedRobustLoss(KernelOf(options.loss), options.robust_scale_m);
    problem->AddResidualBlock(costs[k], losses[k], blocks);
  }
  for (int j : solved_joints) {
    problem->AddResidualBlock(RotationPrior::Create(&prior_sqrt_weight), nullptr, delta[j].data());
  }
  // Twist toward the rest pose on joints with a single child bone (a branching joint's twist
  // is fixed by its branches).
  std::vector<int> children(num_joints, 0), child(num_joints, -1);
  for (int j = 0; j < num_joints; ++j) {
    const int p = skeleton.parent(j);
    if (p >= 0) ++children[p], child[p] = j;
  }
  for (int j : solved_joints) {
    if (children[j] != 1 || j == root) continue;
    const Eigen::Vector3d axis = skeleton.offset(child[j]);
    if (axis.norm() < 1e-9) continue;
    problem->AddResidualBlock(TwistPrior::Create(&twist_sqrt_weight, &state.rotation0,
                                                 &reference_pose.rotation, j, axis.normalized()),
                              nullptr, delta[j].data());
  }
}

void IkSolver::Impl::SetReference(Span<const double> channels) {
  MOCAP_CHECK(channels.size() == static_cast<size_t>(skeleton.num_channels()));
  reference.assign(channels.begin(), channels.end());
  LocalPoseFromChannels(skeleton, reference.data(), &reference_pose);
  reference_rotation.resize(num_joints);
  for (int j = 0; j < num_joints; ++j)
    reference_rotation[j] = reference_pose.rotation[j].toRotationMatrix();
  unscaled_translation_m.resize(num_joints);
  for (int j = 0; j < num_joints; ++j) {
    unscaled_translation_m[j] = reference_pose.translation[j] * map.skeleton_unit_m;
    state.translation_m[j] = unscaled_translation_m[j] * bone_scale[j];
    if (!solved[j]) state.rotation0[j] = reference_pose.rotation[j].toRotationMatrix();
  }
  // The fixed transform above the root.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  std::vector<int> above;
  for (int j = skeleton.parent(root); j >= 0; j = skeleton.parent(j)) above.push_back(j);
  for (auto it = above.rbegin(); it != above.rend(); ++it) {
    x += R * state.translation_m[*it];
    R = R * state.rotation0[*it];
  }
  state.base_rotation = R;
  state.base_position = x;
}

void IkSolver::Impl::ComputeWorld(const std::vector<Eigen::Matrix3d>& rotation0,
                                  const std::vector<Eigen::Vector3d>& translation_m,
                                  const double* root_t) {
  for (int j = 0; j < num_joints; ++j) {
    const Eigen::Vector3d t =
        j == root ? Eigen::Vector3d(root_t[0], root_t[1], root_t[2]) : translation_m[j];
    const int p = skeleton.parent(j);
    if (p < 0) {
      world_position[j] = t;
      world_rotation[j] = rotation0[j];
    } else {
      world_position[j] = world_position[p] + world_rotation[p] * t;
      world_rotation[j] = world_rotation[p] * rotation0[j];
    }
  }
}

double IkSolver::Impl::RmsError(int* used) {
  double sum = 0;
  int n = 0;
  for (int k = 0; k < num_keypoints; ++k) {
    if (weights[k] <= 0) continue;
    sum += (KeypointPosition(k) - targets[k]).squaredNorm();
    ++n;
  }
  if (used) *used = n;
  return n ? std::sqrt(sum / n) : 0.0;
}

void IkSolver::Impl::AddFitPoint(int k) {
  if (k < 0 || weights[k] <= 0) return;
  fit_a.push_back(KeypointPosition(k));
  fit_b.push_back(targets[k]);
  fit_w.push_back(weights[k]);
}

// The reference pose with the root at its reference translation (world_* follow).
void IkSolver::Impl::StartFromReference() {
  for (int j = 0; j < num_joints; ++j) state.rotation0[j] = reference_rotation[j];
  for (int a = 0; a < 3; ++a) root_translation[a] = state.translation_m[root][a];
  ComputeWorld(state.rotation0, state.translation_m, root_translation);
}

// Rigid fit of the torso points of the reference pose onto the measured ones. Pairs enter as
// points (hips) or as a midpoint (shoulders: on many skeletons the reference pose's clavicles
// point elsewhere than the subject's). Empty without three non-collinear points.
std::optional<RigidTransform> IkSolver::Impl::FitTorso() {
  const double reference_t[3] = {state.translation_m[root][0], state.translation_m[root][1],
                                 state.translation_m[root][2]};
  ComputeWorld(reference_rotation, state.translation_m, reference_t);
  AddTorsoPoints();
  return FitRigid(fit_a, fit_b, fit_w);
}

// The torso points (see FitTorso) of the current world pose and their targets, as fit_a, fit_b.
void IkSolver::Impl::AddTorsoPoints() {
  fit_a.clear();
  fit_b.clear();
  fit_w.clear();
  AddFitPoint(left_hip);
  AddFitPoint(right_hip);
  AddFitPoint(mid_hip);
  AddFitPoint(neck);
  if (left_shoulder >= 0 && right_shoulder >= 0 && weights[left_shoulder] > 0 &&
      weights[right_shoulder] > 0) {
    fit_a.push_back(0.5 * (KeypointPosition(left_shoulder) + KeypointPosition(right_shoulder)));
    fit_b.push_back(0.5 * (targets[left_shoulder] + targets[right_shoulder]));
    fit_w.push_back(std::min(weights[left_shoulder], weights[right_shoulder]));
  }
}

// world_from_root' = fit * world_from_root (the current world pose), in the root's parent frame.
void IkSolver::Impl::PlaceRoot(const RigidTransform& fit) {
  const Eigen::Matrix3d root_world = fit.rotation * world_rotation[root];
  const Eigen::Vector3d root_position = fit * world_position[root];
  const Eigen::Vector3d t = state.base_rotation.transpose() * (root_position - state.base_position);
  for (int a = 0; a < 3; ++a) root_translation[a] = t[a];
  if (solved[root]) state.rotation0[root] = state.base_rotation.transpose() * root_world;
  ComputeWorld(state.rotation0, state.translation_m, root_translation);
}

// Every joint below the root, parents first: the rotation about its origin that best points
// it toward its guide keypoints (joints without a used guide keep their rotation).
void IkSolver::Impl::AlignToGuides() {
  for (int j : solved_joints) {
    if (j == root || guides[j].empty()) continue;
    ComputeWorld(state.rotation0, state.translation_m, root_translation);
    fit_a.clear();
    fit_b.clear();
    fit_w.clear();
    for (int k : guides[j]) {
      if (weights[k] <= 0) continue;
      fit_a.push_back(KeypointPosition(k) - world_position[j]);
      fit_b.push_back(targets[k] - world_position[j]);
      fit_w.push_back(weights[k]);
    }
    if (fit_w.empty()) continue;
    const Eigen::Matrix3d turn = FitRotation(fit_a, fit_b, fit_w);
    const Eigen::Matrix3d& parent_world = world_rotation[skeleton.parent(j)];
    state.rotation0[j] = parent_world.transpose() * turn * parent_world * state.rotation0[j];
  }
  ComputeWorld(state.rotation0, state.translation_m, root_translation);
}

bool IkSolver::Impl::Initialise() {
  const std::optional<RigidTransform> fit = FitTorso();
  if (!fit) return false;
  StartFromReference();
  PlaceRoot(*fit);
  AlignToGuides();
  return true;
}

// True when three or more torso points (taken one by one) are not collinear: the keypoints
// give the root an orientation, if not as well as a torso fit does.
bool IkSolver::Impl::CanTurnRoot() {
  fit_a.clear();
  fit_b.clear();
  fit_w.clear();
  for (int k : {left_hip, right_hip, mid_hip, neck, left_shoulder, right_shoulder}) AddFitPoint(k);
  return FitRigid(fit_a, fit_b, fit_w).has_value();
}

// No torso to fit as a whole: the root from the torso points taken one by one when three or
// more are not collinear (returns true), else the reference orientation translated so that
// the used keypoints' (weighted) centroid lands on theirs.
bool IkSolver::Impl::InitialisePartial() {
  StartFromReference();
  fit_a.clear();
  fit_b.clear();
  fit_w.clear();
  for (int k : {left_hip, right_hip, mid_hip, neck, left_shoulder, right_shoulder}) AddFitPoint(k);
  std::optional<RigidTransform> fit = FitRigid(fit_a, fit_b, fit_w);
  const bool turned = fit.has_value();
  if (!fit) {
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    double total = 0;
    for (int k = 0; k < num_keypoints; ++k) {
      if (weights[k] <= 0) continue;
      shift += weights[k] * (targets[k] - KeypointPosition(k));
      total += weights[k];
    }
    fit = RigidTransform{};
    if (total > 0) fit->translation = shift / total;
  }
  PlaceRoot(*fit);
  AlignToGuides();
  return turned;
}

void IkSolver::Impl::UpdateJointConfidence(bool solved_pose) {
  if (!solved_pose) {
    std::fill(joint_confidence.begin(), joint_confidence.end(), 0.0);
    return;
  }
  AddTorsoPoints();
  const bool root_constrained = FitRigid(fit_a, fit_b, fit_w).has_value();
  for (int j = 0; j < num_joints; ++j) {  // parents first (depth-first order)
    double c;
    if (!below_root[j]) {
      c = 1.0;
    } else if (j == root) {
      c = root_constrained ? 1.0 : kUnconstrainedJointConfidence;
    } else if (solved[j]) {
      c = kUnconstrainedJointConfidence;
      for (int k : guides[j]) {
        if (weights[k] > 0) c = 1.0;
      }
    } else {
      c = joint_confidence[skeleton.parent(j)];
    }
    joint_confidence[j] = c;
  }
}

void IkSolver::Impl::RunSolve(int max_iterations, double prior_factor, IkResult* result) {
  prior_sqrt_weight = std::sqrt(options.prior_weight * prior_factor);
  twist_sqrt_weight = std::sqrt(options.twist_prior_weight);
  for (int j : solved_joints) delta[j] = {0, 0, 0};
  solver_options.max_num_iterations = max_iterations;
  ceres::Solve(solver_options, problem.get(), &summary);
  // Fold the increments into the warm start (re-orthonormalised through a quaternion).
  for (int j : solved_joints) {
    const Eigen::Matrix3d R =
        state.rotation0[j] * ExpSo3(Eigen::Map<const Eigen::Vector3d>(delta[j].data()));
    state.rotation0[j] = Eigen::Quaterniond(R).normalized().toRotationMatrix();
    delta[j] = {0, 0, 0};
  }
  ComputeWorld(state.rotation0, state.translation_m, root_translation);
  result->iterations += summary.num_successful_steps + summary.num_unsuccessful_steps;
  result->cost = summary.final_cost;
  result->rms_error_m = RmsError(&result->keypoints_used);
  if (!summary.IsSolutionUsable() || !std::isfinite(result->rms_error_m)) {
    result->status = IkStatus::kNoConvergence;
  } else {
    result->status =
        result->rms_error_m <= options.max_rms_error_m ? IkStatus::kOk : IkStatus::kNoConvergence;
  }
}

void IkSolver::Impl::SolveWithoutOutliers(int max_iterations, double prior_factor,
                                          IkResult* result) {
  constexpr int kMaxRounds = 3;
  const bool may_drop = options.outlier_m > 0;
  if (may_drop) saved_state = state;  // assigned into: no allocation after the first frame
  double start_root[3];
  std::copy(root_translation, root_translation + 3, start_root);
  RunSolve(max_iterations, prior_factor, result);
  if (!may_drop || result->status == IkStatus::kOk) return;
  saved_weights = weights;
  // Outliers are a minority, far from the solve and far beyond the frame's typical miss. A
  // solve that misses most keypoints by much (a jump the warm start did not reach) has none:
  // it fails, and the caller initialises afresh.
  const int usable = result->keypoints_used;
  const int max_dropped = std::min(usable / 2, usable - options.min_keypoints);
  int dropped = 0;
  // The solve without them may bare more: the rest of a leg that its foot pulled toward the
  // wrong person.
  for (int round = 0; round < kMaxRounds && summary.IsSolutionUsable(); ++round) {
    residual.assign(num_keypoints, 0.0);
    sorted_residual.clear();
    for (int k = 0; k < num_keypoints; ++k) {
      if (weights[k] <= 0) continue;
      residual[k] = (KeypointPosition(k) - targets[k]).norm();
      sorted_residual.push_back(residual[k]);
    }
    if (sorted_residual.empty()) break;
    const double threshold = std::max(options.outlier_m, 3 * MedianInPlace(&sorted_residual));
    int drop = 0;
    for (int k = 0; k < num_keypoints; ++k) drop += weights[k] > 0 && residual[k] > threshold;
    if (drop == 0 || dropped + drop > max_dropped) break;
    for (int k = 0; k < num_keypoints; ++k) {
      if (weights[k] > 0 && residual[k] > threshold) {
        weights[k] = 0;
        costs[k]->set_active(false);
      }
    }
    dropped += drop;
    // From the frame's start again: the prior pulls toward it, not toward the failed solve.
    state = saved_state;
    std::copy(start_root, start_root + 3, root_translation);
    RunSolve(max_iterations, prior_factor, result);
  }
  if (result->status == IkStatus::kOk) {
    result->outliers = dropped;
    return;
  }
  weights = saved_weights;
  for (int k = 0; k < num_keypoints; ++k) {
    if (costs[k]) costs[k]->set_active(weights[k] > 0);
  }
  result->rms_error_m = RmsError(&result->keypoints_used);
}

void IkSolver::Impl::WriteOutput(Span<double> channels_out) {
  const double unit = map.skeleton_unit_m;
  for (int j = 0; j < num_joints; ++j) {
    const Eigen::Quaterniond q = below_root[j] ? Eigen::Quaterniond(state.rotation0[j]).normalized()
                                               : reference_pose.rotation[j];
    pose.rotation[j] = has_previous ? NearestSign(q, pose.rotation[j]) : q;
    pose.translation[j] = state.translation_m[j] / unit;
  }
  pose.translation[root] =
      Eigen::Vector3d(root_translation[0], root_translation[1], root_translation[2]) / unit;
  ChannelsFromLocalPose(skeleton, pose, has_previous ? previous_channels.data() : nullptr,
                        channels_out.data());
  std::copy(channels_out.begin(), channels_out.end(), previous_channels.begin());
  has_previous = true;
}

void IkSolver::Impl::Hold(Span<double> channels_out) const {
  const std::vector<double>& source = has_previous ? previous_channels : reference;
  std::copy(source.begin(), source.end(), channels_out.begin());
}

IkSolver::IkSolver(const Skeleton& skeleton, const KeypointMap& map, IkOptions options)
    : impl_(std::make_unique<Impl>(skeleton, map, options)) {}
IkSolver::~IkSolver() = default;
IkSolver::IkSolver(IkSolver&&) noexcept = default;
IkSolver& IkSolver::operator=(IkSolver&&) noexcept = default;

IkResult IkSolver::Solve(Span<const Eigen::Vector3d> keypoints_m, Span<const double> weights,
                         Span<double> channels_out) {
  Impl& m = *impl_;
  MOCAP_CHECK(keypoints_m.size() == static_cast<size_t>(m.num_keypoints));
  MOCAP_CHECK(weights.size() == static_cast<size_t>(m.num_keypoints));
  MOCAP_CHECK(channels_out.size() == static_cast<size_t>(m.skeleton.num_channels()));
  IkResult result;
  int usable = 0;
  for (int k = 0; k < m.num_keypoints; ++k) {
    const double w = weights[k];
    if (!std::isfinite(w) || w < 0) {
      result.status = IkStatus::kInvalidInput;
      m.Hold(channels_out);
      m.UpdateJointConfidence(false);
      return result;
    }
    const bool use = m.costs[k] && w > 0 && Finite(keypoints_m[k]);
    m.weights[k] = use ? w * m.map_weights[k] : 0.0;
    if (use) {
      m.targets[k] = keypoints_m[k];
      ++usable;
    }
  }
  result.keypoints_used = usable;
  for (int k = 0; k < m.num_keypoints; ++k) {
    if (!m.costs[k]) continue;
    m.costs[k]->set_active(m.weights[k] > 0);
    m.costs[k]->set_target(m.targets[k]);
    m.losses[k]->set_weight(m.weights[k] > 0 ? m.weights[k] : 1.0);
  }

  using Start = Impl::Start;
  if (usable >= m.options.min_keypoints) {
    if (m.start == Start::kTracked) {
      m.SolveWithoutOutliers(m.options.max_iterations, 1.0, &result);
      if (result.status == IkStatus::kOk) return m.Finish(result, channels_out);
      m.start = Start::kNone;  // lost: try afresh
    }
    if (m.Initialise()) {
      result.initialised = true;
      m.SolveWithoutOutliers(m.options.init_max_iterations, m.options.init_prior_factor,
                             &result);
      m.start = result.status == IkStatus::kOk ? Start::kTracked : Start::kNone;
      return m.Finish(result, channels_out);
    }
  }
  // Too few keypoints for a full solve, or no torso to initialise from.
  if (m.options.partial_min_keypoints == 0 || usable < m.options.partial_min_keypoints) {
    result.status = IkStatus::kTooFewKeypoints;
    m.Hold(channels_out);
    m.UpdateJointConfidence(false);
    return result;
  }
  Start next = m.start;
  if (m.start == Start::kNone || (m.start == Start::kWeakMoved && m.CanTurnRoot())) {
    next = m.InitialisePartial() ? Start::kWeakTurned : Start::kWeakMoved;
    result.initialised = true;
    m.RunSolve(m.options.init_max_iterations, m.options.init_prior_factor, &result);
  } else if (m.start != Start::kTracked) {  // a guess: the keypoints may pull it far
    m.RunSolve(m.options.init_max_iterations, m.options.init_prior_factor, &result);
  } else {
    m.RunSolve(m.options.max_iterations, 1.0, &result);
  }
  if (result.status == IkStatus::kOk) {
    result.status = IkStatus::kPartial;
    m.start = next;
  } else {
    m.start = Start::kNone;
  }
  return m.Finish(result, channels_out);
}

const LocalPose& IkSolver::pose() const { return impl_->pose; }
void IkSolver::Reset() { impl_->start = Impl::Start::kNone; }
const std::vector<double>& IkSolver::joint_confidence() const { return impl_->joint_confidence; }
void IkSolver::SetReferenceChannels(Span<const double> channels) { impl_->SetReference(channels); }
const std::vector<double>& IkSolver::bone_scale() const { return impl_->bone_scale; }
int IkSolver::root_joint() const { return impl_->root; }
const Skeleton& IkSolver::skeleton() const { return impl_->skeleton; }
const IkOptions& IkSolver::options() const { return impl_->options; }

void IkSolver::SetBoneScales(Span<const double> bone_scale) {
  Impl& m = *impl_;
  MOCAP_CHECK(bone_scale.size() == static_cast<size_t>(m.num_joints));
  for (int j = 0; j < m.num_joints; ++j) {
    MOCAP_CHECK(std::isfinite(bone_scale[j]) && bone_scale[j] > 0);
    m.bone_scale[j] = bone_scale[j];
    m.state.translation_m[j] = m.unscaled_translation_m[j] * bone_scale[j];
  }
}

Skeleton IkSolver::ScaledSkeleton() const {
  std::vector<Eigen::Vector3d> offsets(impl_->num_joints);
  for (int j = 0; j < impl_->num_joints; ++j)
    offsets[j] = impl_->skeleton.offset(j) * impl_->bone_scale[j];
  return impl_->skeleton.WithOffsets(offsets);
}

BoneScaleResult IkSolver::CalibrateBoneScales(Span<const Eigen::Vector3d> keypoints_m,
                                                Span<const double> weights,
                                                const BoneScaleOptions& options) {
  options.Check();
  Impl& m = *impl_;
  const size_t n = static_cast<size_t>(m.num_keypoints);
  MOCAP_CHECK(keypoints_m.size() % n == 0 && weights.size() == keypoints_m.size());
  const int num_frames = static_cast<int>(keypoints_m.size() / n);
  std::vector<int> frames;
  if (num_frames <= options.max_frames) {
    for (int f = 0; f < num_frames; ++f) frames.push_back(f);
  } else {
    for (int i = 0; i < options.max_frames; ++i) {
      frames.push_back(
          static_cast<int>(std::lround(double(i) * (num_frames - 1) / (options.max_frames - 1))));
    }
  }

  // Start from the skeleton as it is and track the chosen frames.
  m.bone_scale.assign(m.num_joints, 1.0);
  for (int j = 0; j < m.num_joints; ++j) m.state.translation_m[j] = m.unscaled_translation_m[j];
  Reset();
  struct FrameFit {
    int frame;
    ChainState state;
    std::array<double, 3> root_translation;
    std::vector<double> weights;
  };
  std::vector<FrameFit> fits;
  fits.reserve(frames.size());
  std::vector<double> channels(m.skeleton.num_channels());
  for (int f : frames) {
    const IkResult r = Solve(keypoints_m.subspan(f * n, n), weights.subspan(f * n, n), channels);
    if (r.status != IkStatus::kOk) continue;
    fits.push_back({f,
                    m.state,
                    {m.root_translation[0], m.root_translation[1], m.root_translation[2]},
                    m.weights});
  }
  BoneScaleResult result;
  result.frames_used = static_cast<int>(fits.size());
  if (fits.size() < 3) {
    result.status = IkStatus::kTooFewKeypoints;
    result.bone_scale = m.bone_scale;
    Reset();
    return result;
  }

  // Poses of every frame and the bone scales together.
  ceres::Problem problem;
  std::vector<double> scales(m.num_scale_groups, 1.0);
  std::vector<std::vector<std::array<double, 3>>> deltas(
      fits.size(), std::vector<std::array<double, 3>>(m.num_joints, {0, 0, 0}));
  const double prior_sqrt_weight = std::sqrt(options.pose_prior_weight);
  std::vector<BlockRef> refs;
  std::vector<double*> blocks;
  for (size_t i = 0; i < fits.size(); ++i) {
    FrameFit& fit = fits[i];
    const Eigen::Vector3d* frame_keypoints = keypoints_m.data() + fit.frame * n;
    for (int k = 0; k < m.num_keypoints; ++k) {
      if (fit.weights[k] <= 0) continue;
      ChainLayout layout = m.BuildChain(k, /*with_scales=*/true, &refs);
      blocks.clear();
      for (const BlockRef& r : refs) {
        switch (r.kind) {
          case BlockRef::kRootTranslation:
            blocks.push_back(fit.root_translation.data());
            break;
          case BlockRef::kRotation:
            blocks.push_back(deltas[i][r.index].data());
            break;
          case BlockRef::kScale:
            blocks.push_back(&scales[r.index]);
            break;
        }
      }
      auto* cost = new KeypointCost(&fit.state, std::move(layout), m.offsets_m[k]);
      cost->set_target(frame_keypoints[k]);
      auto* loss = new WeightedRobustLoss(KernelOf(m.options.loss), m.options.robust_scale_m);
      loss->set_weight(fit.weights[k]);
      problem.AddResidualBlock(cost, loss, blocks);
    }
    for (int j : m.solved_joints) {
      problem.AddResidualBlock(RotationPrior::Create(&prior_sqrt_weight), nullptr,
                               deltas[i][j].data());
    }
  }
  const double scale_sqrt_weight = std::sqrt(options.scale_prior_weight * fits.size());
  for (int g = 0; g < m.num_scale_groups; ++g) {
    if (!problem.HasParameterBlock(&scales[g])) continue;
    problem.AddResidualBlock(ScalePrior::Create(scale_sqrt_weight), nullptr, &scales[g]);
    problem.SetParameterLowerBound(&scales[g], 0, options.min_scale);
    problem.SetParameterUpperBound(&scales[g], 0, options.max_scale);
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  for (int j = 0; j < m.num_joints; ++j) {
    if (m.scale_group[j] >= 0) m.bone_scale[j] = scales[m.scale_group[j]];
    m.state.translation_m[j] = m.unscaled_translation_m[j] * m.bone_scale[j];
  }
  // Fit error with the scaled skeleton.
  double sum = 0;
  int count = 0;
  for (size_t i = 0; i < fits.size(); ++i) {
    std::vector<Eigen::Matrix3d> rotation = fits[i].state.rotation0;
    for (int j : m.solved_joints) {
      rotation[j] = rotation[j] * ExpSo3(Eigen::Map<const Eigen::Vector3d>(deltas[i][j].data()));
    }
    m.ComputeWorld(rotation, m.state.translation_m, fits[i].root_translation.data());
    for (int k = 0; k < m.num_keypoints; ++k) {
      if (fits[i].weights[k] <= 0) continue;
      sum += (m.KeypointPosition(k) - keypoints_m[fits[i].frame * n + k]).squaredNorm();
      ++count;
    }
  }
  result.rms_error_m = count ? std::sqrt(sum / count) : 0.0;
  result.status = summary.IsSolutionUsable() ? IkStatus::kOk : IkStatus::kNoConvergence;
  result.bone_scale = m.bone_scale;
  Reset();
  return result;
}

}  // namespace mocap
