// mocap session info
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <set>

#include "capture/session.h"
#include "service/cli/commands.h"
#include "session.pb.h"

namespace mocap::cli {
namespace {

int RunInfo(const std::string& path) {
  SessionReader reader(path);
  const SessionHeader& h = reader.header();
  std::printf("%s: session format %u, written by %s, %s\n", path.c_str(), h.format_version,
              h.software_version.c_str(), h.source.c_str());
  std::printf("  %d cameras, layout %s, %.3f fps%s\n", h.rig.size(), h.keypoint_layout.c_str(),
              h.frame_rate_hz, h.skeleton_bvh.empty() ? "" : ", skeleton included");
  pb::SessionRecord record;
  uint64_t inputs = 0, outputs = 0, truths = 0;
  std::set<int64_t> frames;
  std::map<std::string, uint64_t> per_camera;
  int64_t first_ns = 0, last_ns = 0;
  while (reader.Next(&record)) {
    switch (record.record_case()) {
      case pb::SessionRecord::kInput: {
        const pb::Keypoints2D& k = record.input().keypoints();
        if (inputs == 0) first_ns = k.capture_time_ns();
        last_ns = k.capture_time_ns();
        frames.insert(k.frame_number());
        ++per_camera[k.camera()];
        ++inputs;
        break;
      }
      case pb::SessionRecord::kOutput:
        ++outputs;
        break;
      case pb::SessionRecord::kTruth:
        ++truths;
        break;
      default:
        break;
    }
  }
  std::printf(
      "  %llu input views over %zu frames (%.3f s), %llu output frames, %llu ground-truth frames\n",
      static_cast<unsigned long long>(inputs), frames.size(), (last_ns - first_ns) * 1e-9,
      static_cast<unsigned long long>(outputs), static_cast<unsigned long long>(truths));
  for (const Camera& c : h.rig.cameras) {
    std::printf("  %s: %llu views\n", c.name.c_str(),
                static_cast<unsigned long long>(per_camera[c.name]));
  }
  if (reader.truncated()) {
    std::fflush(stdout);
    std::cerr << "warning: " << reader.warning() << "\n";
  }
  return 0;
}

}  // namespace

void AddSessionCommands(CLI::App& app) {
  CLI::App* session = app.add_subcommand("session", "Inspect recorded session files");
  session->require_subcommand(1);
  auto file = std::make_shared<std::string>();
  CLI::App* info = session->add_subcommand("info",
                                           "Header (cameras, layout, frame rate, who wrote it) and "
                                           "record counts. A file cut short is read up "
                                           "to its last whole record with a warning; a corrupt "
                                           "record is an error naming its byte offset.");
  info->add_option("file", *file, "session file")->required();
  info->callback([file] { throw CliExit{RunInfo(*file)}; });
}

}  // namespace mocap::cli
