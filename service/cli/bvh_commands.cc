// mocap bvh info | convert
#include <cstdio>
#include <iostream>
#include <memory>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "service/cli/commands.h"

namespace mocap::cli {
namespace {

int RunInfo(const std::vector<std::string>& files) {
  int failures = 0;
  for (const std::string& path : files) {
    try {
      const Bvh bvh = ReadBvh(path);
      const Skeleton& s = bvh.skeleton;
      int end_sites = 0;
      for (int j = 0; j < s.num_joints(); ++j) end_sites += s.is_end_site(j);
      std::printf("%s: %d joints, %d end sites, %d channels, %d frames, %.3f fps, %.3f s\n",
                  path.c_str(), s.num_joints() - end_sites, end_sites, s.num_channels(),
                  bvh.motion.num_frames, bvh.motion.fps(), bvh.motion.duration_s());
    } catch (const InputError& e) {
      std::fflush(stdout);
      std::cerr << e.what() << "\n";
      ++failures;
    }
  }
  return failures ? 1 : 0;
}

}  // namespace

void AddBvhCommands(CLI::App& app) {
  CLI::App* bvh = app.add_subcommand("bvh", "Inspect and convert BVH motion files");
  bvh->require_subcommand(1);

  auto files = std::make_shared<std::vector<std::string>>();
  CLI::App* info = bvh->add_subcommand(
      "info",
      "One line per file: joints, end sites, channels, frames, fps, duration. "
      "A malformed file prints FILE:LINE: message and makes the exit status 1.");
  info->add_option("files", *files, "BVH files")->required();
  info->callback([files] { throw CliExit{RunInfo(*files)}; });

  struct ConvertArgs {
    std::string in, out;
    bool rotations_only = false;
  };
  auto args = std::make_shared<ConvertArgs>();
  CLI::App* convert = bvh->add_subcommand("convert", "Read a BVH file and write it again");
  convert->add_option("in", args->in, "input BVH")->required();
  convert->add_option("out", args->out, "output BVH")->required();
  convert->add_flag(
      "--rotations-only", args->rotations_only,
      "drop position channels that only repeat a joint's offset (all below the "
      "root in real files), leaving the root's and any that move: the paper's layout");
  convert->callback([args] {
    Bvh motion = ReadBvh(args->in);
    if (args->rotations_only) motion = RotationsOnly(motion);
    WriteBvh(args->out, motion.skeleton, motion.motion);
    std::printf("%s: %d channels, %d frames\n", args->out.c_str(), motion.skeleton.num_channels(),
                motion.motion.num_frames);
  });
}

}  // namespace mocap::cli
