#include "service/config.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "ik/input_error.h"
#include "service/clients/cpp/curve_keys.h"
#include "service/data_paths.h"
#include "tests/ik/test_paths.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

// Parses `yaml` and returns the error message ("" when it parsed).
std::string ErrorOf(const std::string& yaml, int* line = nullptr) {
  try {
    ParseConfig(yaml, "test.yaml", test::ShippedDataPath(""));
  } catch (const InputError& e) {
    if (line) *line = e.line();
    return e.what();
  }
  return "";
}

// A recorded session's YAML without `line` (a key that sessions recorded before it lack); a
// test failure where the YAML does not hold it.
std::string WithoutLine(std::string yaml, const std::string& line) {
  const size_t at = yaml.find(line);
  if (at == std::string::npos) {
    ADD_FAILURE() << "no line '" << line << "' in:\n" << yaml;
    return yaml;
  }
  return yaml.erase(at, line.size());
}

TEST(Config, EmbeddedDefaultRunsTheSyntheticRigOnLoopback) {
  const Config c = DefaultConfig();
  EXPECT_EQ(c.input.source, SourceKind::kSynthetic);
  EXPECT_TRUE(std::filesystem::exists(c.input.synthetic.clip)) << c.input.synthetic.clip;
  EXPECT_NE(c.input.synthetic.clip.find("walk_normal.bvh"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(c.input.synthetic.distractor_clip));
  EXPECT_TRUE(std::filesystem::exists(c.skeleton.keypoint_map));
  EXPECT_EQ(c.publish.data_endpoint, "tcp://127.0.0.1:5570");
  EXPECT_EQ(c.publish.control_endpoint, "tcp://127.0.0.1:5571");
  EXPECT_TRUE(IsLocalEndpoint(c.publish.data_endpoint));
}

// The embedded default filters with what measures best on the chain's own output (the bundled
// model at L = 4, README), and so does a config without a filter section; `kind: model` alone
// finds the bundled model.
TEST(Config, TheDefaultFilterIsTheBundledModelAndKindModelFindsIt) {
  const Config c = DefaultConfig();
  EXPECT_EQ(c.filter.kind, "model");
  EXPECT_EQ(c.filter.lookahead, 4);
  EXPECT_TRUE(std::filesystem::exists(c.filter.model)) << c.filter.model;
  const Config unfiltered =
      ParseConfig("logging:\n  level: warn\n", "test.yaml", test::ShippedDataPath(""));
  EXPECT_EQ(unfiltered.filter.kind, "model");
  EXPECT_EQ(unfiltered.filter.model, c.filter.model);
  const Config model =
      ParseConfig("filter:\n  kind: model\n", "test.yaml", test::ShippedDataPath(""));
  EXPECT_EQ(model.filter.kind, "model");
  EXPECT_TRUE(std::filesystem::exists(model.filter.model)) << model.filter.model;
  EXPECT_EQ(std::filesystem::path(model.filter.model).filename(), "default.pt");
}

TEST(Config, APathTheSystemCannotLookUpIsRefusedNamingTheField) {
  // A file name over the system's 255 bytes: the lookup fails (ENAMETOOLONG), which must be an
  // InputError naming the field, not a filesystem_error (found by config_fuzz).
  const std::string name(300, 'x');
  for (const std::string& yaml :
       {"input:\n  source: zmq\n  calibration: " + name + "/calib.toml\n",
        "input:\n  source: replay\n  replay:\n    files: [" + name + ".mocap]\n"}) {
    const std::string error = ErrorOf(yaml);
    EXPECT_NE(error.find("cannot read"), std::string::npos) << error;
    EXPECT_NE(error.find("too long"), std::string::npos) << error;
    EXPECT_NE(error.find(yaml.find("replay:") != std::string::npos ? "files" : "calibration"),
              std::string::npos)
        << error;
  }
  EXPECT_NE(ErrorOf("input:\n  source: zmq\n  calibration: nowhere.toml\n").find("no such file"),
            std::string::npos);
}

TEST(Config, EmptyFileIsTheDefault) {
  const Config c = ParseConfig("", "empty.yaml", "");
  EXPECT_EQ(c.input.source, SourceKind::kSynthetic);
  EXPECT_EQ(c.publish.send_hwm, DefaultConfig().publish.send_hwm);
}

TEST(Config, UnknownKeyNamesTheFieldAndLine) {
  int line = 0;
  const std::string e = ErrorOf("publish:\n  send_hwm: 4\n  sendhwm: 3\n", &line);
  EXPECT_NE(e.find("test.yaml:3:"), std::string::npos) << e;
  EXPECT_NE(e.find("'publish.sendhwm'"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_EQ(line, 3);
  EXPECT_NE(ErrorOf("inputs: {}\n").find("'inputs': unknown key"), std::string::npos);
  EXPECT_NE(ErrorOf("input:\n  synthetic:\n    camras: 4\n").find("'input.synthetic.camras'"),
            std::string::npos);
}

TEST(Config, WrongTypeNamesTheField) {
  std::string e = ErrorOf("publish:\n  send_hwm: lots\n");
  EXPECT_NE(e.find("'publish.send_hwm': expected an integer, got 'lots'"), std::string::npos) << e;
  e = ErrorOf("logging:\n  json: maybe\n");
  EXPECT_NE(e.find("'logging.json': expected true or false"), std::string::npos) << e;
  e = ErrorOf("filter: [1, 2]\n");
  EXPECT_NE(e.find("'filter': expected a mapping"), std::string::npos) << e;
  e = ErrorOf("input:\n  synthetic:\n    noise_px: [1]\n");
  EXPECT_NE(e.find("'input.synthetic.noise_px': expected a number"), std::string::npos) << e;
}

TEST(Config, OutOfRangeAndUnknownChoicesAreRefused) {
  std::string e = ErrorOf("input:\n  synthetic:\n    cameras: 1\n");
  EXPECT_NE(e.find("'input.synthetic.cameras': must be in [2, 32], got 1"), std::string::npos) << e;
  e = ErrorOf("filter:\n  kind: kalman\n");
  EXPECT_NE(e.find("'filter.kind': 'kalman' is not one of"), std::string::npos) << e;
  e = ErrorOf("input:\n  layout: COCO_18\n");
  EXPECT_NE(e.find("'input.layout': unknown layout 'COCO_18'"), std::string::npos) << e;
  e = ErrorOf("logging:\n  level: loud\n");
  EXPECT_NE(e.find("'logging.level'"), std::string::npos) << e;
  e = ErrorOf("filter:\n  lookahead_ms: -5\n");
  EXPECT_NE(e.find("'filter.lookahead_ms'"), std::string::npos) << e;
}

TEST(Config, TheEmbeddedDefaultsRigHasTheRealisticDetector) {
  const Config c = DefaultConfig();
  EXPECT_EQ(c.input.synthetic.detector, SynthDetector::kRealistic);
  EXPECT_DOUBLE_EQ(c.input.synthetic.noise_scale, 1.0);
  const SyntheticInputConfig white =
      ParseConfig("input:\n  synthetic:\n    detector: white\n    noise_scale: 2\n"
                  "    realistic:\n      drift_time_s: 0.5\n      keypoint_factors: {hip: 2}\n",
                  "test.yaml", test::ShippedDataPath(""))
          .input.synthetic;
  EXPECT_EQ(white.detector, SynthDetector::kWhite);
  EXPECT_DOUBLE_EQ(white.noise_scale, 2.0);
  EXPECT_DOUBLE_EQ(white.realistic.drift_time_s, 0.5);
  EXPECT_DOUBLE_EQ(white.realistic.keypoint_factors.hip, 2.0);
}

TEST(Config, OutOfRangeDetectorParametersAreRefusedByName) {
  std::string e = ErrorOf("input:\n  synthetic:\n    detector: pink\n");
  EXPECT_NE(e.find("'input.synthetic.detector': 'pink' is not one of"), std::string::npos) << e;
  e = ErrorOf("input:\n  synthetic:\n    noise_scale: 0\n");
  EXPECT_NE(e.find("'input.synthetic.noise_scale': must be in"), std::string::npos) << e;
  e = ErrorOf("input:\n  synthetic:\n    realistic:\n      drift_time_s: 0\n");
  EXPECT_NE(e.find("'input.synthetic.realistic.drift_time_s': must be in"), std::string::npos)
      << e;
  e = ErrorOf("input:\n  synthetic:\n    realistic:\n      drift_share: 1.5\n");
  EXPECT_NE(e.find("'input.synthetic.realistic.drift_share'"), std::string::npos) << e;
  e = ErrorOf("input:\n  synthetic:\n    realistic:\n      offset_back_frac: -0.1\n");
  EXPECT_NE(e.find("'input.synthetic.realistic.offset_back_frac'"), std::string::npos) << e;
  e = ErrorOf("input:\n  synthetic:\n    realistic:\n      keypoint_factors: {hip: -1}\n");
  EXPECT_NE(e.find("'input.synthetic.realistic.keypoint_factors.hip'"), std::string::npos) << e;
  e = ErrorOf("input:\n  synthetic:\n    realistic:\n      gross_min_frac: 0.3\n");
  EXPECT_NE(e.find("'input.synthetic.realistic.gross_max_frac': must not be below"),
            std::string::npos)
      << e;
  e = ErrorOf("input:\n  synthetic:\n    realistic:\n      drift: 1\n");
  EXPECT_NE(e.find("'input.synthetic.realistic.drift': unknown key"), std::string::npos) << e;
}

TEST(Config, MissingFileNamesTheField) {
  const std::string e = ErrorOf("skeleton:\n  bvh: no/such/skeleton.bvh\n");
  EXPECT_NE(e.find("'skeleton.bvh': no such file"), std::string::npos) << e;
  EXPECT_NE(e.find("skeleton.bvh"), std::string::npos) << e;
  EXPECT_NE(ErrorOf("input:\n  synthetic:\n    clip: nope.bvh\n")
                .find("'input.synthetic.clip': no such file"),
            std::string::npos);
  EXPECT_THROW(LoadConfig("/no/such/mocapd.yaml"), InputError);
}

TEST(Config, RelativePathsFollowTheConfigFileAndVariablesExpand) {
  const std::filesystem::path dir = test::TempDir("config");
  std::filesystem::copy_file(test::DataPath("bvh/tiny.bvh"), dir / "skel.bvh",
                             std::filesystem::copy_options::overwrite_existing);
  const auto path = dir / "mocapd.yaml";
  std::ofstream(path) << "skeleton:\n  bvh: skel.bvh\n  keypoint_map: ${MOCAP_DATA}/keypoint_maps/"
                         "bandai_namco_coco17.yaml\n";
  const Config c = LoadConfig(path.string());
  EXPECT_EQ(c.skeleton.bvh, (dir / "skel.bvh").string());
  EXPECT_EQ(c.skeleton.keypoint_map, BundledDataDir() + "/keypoint_maps/bandai_namco_coco17.yaml");
  EXPECT_NE(ErrorOf("skeleton:\n  bvh: ${NO_SUCH_VARIABLE_X}/a.bvh\n").find("unknown variable"),
            std::string::npos);
}

TEST(Config, YamlSyntaxErrorsGiveTheLine) {
  int line = 0;
  const std::string e = ErrorOf("publish:\n  send_hwm: 4\n bad: [\n", &line);
  EXPECT_NE(e.find("YAML syntax"), std::string::npos) << e;
  EXPECT_GT(line, 0);
}

TEST(Config, SourceSpecificRequirements) {
  std::string e = ErrorOf("input:\n  source: zmq\n");
  EXPECT_NE(e.find("'input.zmq.cameras'"), std::string::npos) << e;
  e = ErrorOf("input:\n  source: zmq\n  zmq:\n    cameras:\n      - {name: a}\n");
  EXPECT_NE(e.find("'input.zmq.cameras[0].endpoint': required"), std::string::npos) << e;
  e = ErrorOf(
      "input:\n  source: zmq\n  calibration: ${MOCAP_DATA}/clips/walk_normal.bvh\n  zmq:\n    "
      "cameras:\n"
      "      - {name: a, endpoint: 'tcp://127.0.0.1:7000'}\n      - {name: a, endpoint: "
      "'tcp://127.0.0.1:7001'}\n");
  EXPECT_NE(e.find("'input.zmq.cameras[1].name': camera 'a' is listed twice"), std::string::npos)
      << e;
  // No rate for live cameras is no reason to assume 30 fps.
  e = ErrorOf(
      "input:\n  source: zmq\n  calibration: ${MOCAP_DATA}/clips/walk_normal.bvh\n  zmq:\n    "
      "cameras:\n      - {name: a, endpoint: 'tcp://127.0.0.1:7000'}\n");
  EXPECT_NE(e.find("'input.fps': required with input.source: zmq"), std::string::npos) << e;
  e = ErrorOf("input:\n  source: replay\n");
  EXPECT_NE(e.find("'input.replay.files'"), std::string::npos) << e;
  e = ErrorOf("publish:\n  data_endpoint: 127.0.0.1:5570\n");
  EXPECT_NE(e.find("'publish.data_endpoint'"), std::string::npos) << e;
}

TEST(Config, BindingBeyondLoopbackRequiresCurve) {
  std::string e = ErrorOf("publish:\n  data_endpoint: 'tcp://*:5570'\n");
  EXPECT_NE(e.find("'publish.curve.secret_key_file': required when binding beyond loopback"),
            std::string::npos)
      << e;
  e = ErrorOf("publish:\n  control_endpoint: 'tcp://0.0.0.0:5571'\n");
  EXPECT_NE(e.find("'publish.curve.secret_key_file'"), std::string::npos) << e;
  const std::filesystem::path dir = test::TempDir("config");
  WriteCurveKeyFiles((dir / "server").string(), GenerateCurveKeyPair());
  const Config c = ParseConfig(
      "publish:\n  data_endpoint: 'tcp://*:5570'\n  curve:\n    secret_key_file: server.secret\n",
      "test.yaml", dir.string());
  EXPECT_EQ(c.publish.curve_secret_key_file, (dir / "server.secret").string());
}

TEST(Config, ViewerListensOnLoopbackByDefaultAndBeyondOnlyWhenAllowed) {
  EXPECT_EQ(DefaultConfig().viewer.listen, "127.0.0.1:8080");
  EXPECT_EQ(ParseConfig("", "empty.yaml", "").viewer.listen, "127.0.0.1:8080");
  EXPECT_EQ(ParseConfig("viewer:\n  listen: ''\n", "off.yaml", "").viewer.listen, "");
  EXPECT_EQ(ParseConfig("viewer:\n  listen: '[::1]:0'\n", "v6.yaml", "").viewer.listen, "[::1]:0");
  std::string e = ErrorOf("viewer:\n  listen: '0.0.0.0:8080'\n");
  EXPECT_NE(
      e.find("'viewer.allow_remote': required to serve the viewer beyond loopback (0.0.0.0:8080)"),
      std::string::npos)
      << e;
  const Config c =
      ParseConfig("viewer:\n  listen: '0.0.0.0:8080'\n  allow_remote: true\n", "t.yaml", "");
  EXPECT_TRUE(c.viewer.allow_remote);
  for (const char* bad :
       {"8080", "localhost", "127.0.0.1:", "127.0.0.1:99999", "::1:8080", "127.0.0.1:80a"}) {
    e = ErrorOf(std::string("viewer:\n  listen: '") + bad + "'\n");
    EXPECT_NE(
        e.find("test.yaml:2: field 'viewer.listen': '" + std::string(bad) + "' is not HOST:PORT"),
        std::string::npos)
        << e;
  }
  e = ErrorOf("viewer:\n  max_clients: 0\n");
  EXPECT_NE(e.find("'viewer.max_clients'"), std::string::npos) << e;
  e = ErrorOf("viewer:\n  web_root: /no/such/folder\n");
  EXPECT_NE(e.find("'viewer.web_root'"), std::string::npos) << e;
  // Set in code, checked again.
  Config code = DefaultConfig();
  code.viewer.listen = "192.168.1.10:8080";
  EXPECT_THROW(CheckConfig(code), InputError);
}

TEST(Config, ProcessingSettingsRoundTripAndOldSessionsKeepTheFixedAssemblyWait) {
  Config recording = DefaultConfig();
  recording.input.assembly_adaptive_timeout = true;
  recording.input.assembly_min_timeout_ms = 2.5;
  recording.input.assembly_timeout_frames = 2.0;
  Config replay = DefaultConfig();
  replay.input.assembly_adaptive_timeout = false;
  ApplyProcessingConfig(ProcessingConfigYaml(recording), "session.mcs", &replay);
  EXPECT_TRUE(replay.input.assembly_adaptive_timeout);
  EXPECT_EQ(replay.input.assembly_min_timeout_ms, 2.5);
  EXPECT_EQ(replay.input.assembly_timeout_frames, 2.0);
  EXPECT_EQ(ProcessingConfigYaml(replay), ProcessingConfigYaml(recording));
  // A session recorded before the adaptive wait existed has no such key: it waited the whole
  // timeout, and so does its replay.
  const std::string old_yaml =
      WithoutLine(ProcessingConfigYaml(recording), "  assembly_adaptive_timeout: true\n");
  Config old_replay = DefaultConfig();
  ApplyProcessingConfig(old_yaml, "old.mcs", &old_replay);
  EXPECT_FALSE(old_replay.input.assembly_adaptive_timeout);
  // A lookahead given as a time is recorded as such.
  recording.filter.lookahead_ms = 133.3;
  Config timed = DefaultConfig();
  ApplyProcessingConfig(ProcessingConfigYaml(recording), "session.mcs", &timed);
  ASSERT_TRUE(timed.filter.lookahead_ms.has_value());
  EXPECT_DOUBLE_EQ(*timed.filter.lookahead_ms, 133.3);
  recording.filter.lookahead_ms.reset();
  // Likewise the filter's centroid anchoring: on by default, recorded, off where not recorded.
  EXPECT_TRUE(DefaultConfig().filter.anchor_centroid);
  recording.filter.anchor_centroid = false;
  Config anchored = DefaultConfig();
  ApplyProcessingConfig(ProcessingConfigYaml(recording), "session.mcs", &anchored);
  EXPECT_FALSE(anchored.filter.anchor_centroid);
  recording.filter.anchor_centroid = true;
  std::string unanchored_yaml = ProcessingConfigYaml(recording);
  const size_t key = unanchored_yaml.find("  anchor_centroid: true\n");
  ASSERT_NE(key, std::string::npos) << unanchored_yaml;
  ApplyProcessingConfig(unanchored_yaml, "session.mcs", &anchored);
  EXPECT_TRUE(anchored.filter.anchor_centroid);
  unanchored_yaml.erase(key, std::string("  anchor_centroid: true\n").size());
  ApplyProcessingConfig(unanchored_yaml, "old.mcs", &anchored);
  EXPECT_FALSE(anchored.filter.anchor_centroid);
  // And the IK's outlier distance: recorded, 0 (off) where not recorded.
  EXPECT_EQ(DefaultConfig().ik.outlier_m, 0.15);
  recording.ik.outlier_m = 0.25;
  Config dropping = DefaultConfig();
  ApplyProcessingConfig(ProcessingConfigYaml(recording), "session.mcs", &dropping);
  EXPECT_EQ(dropping.ik.outlier_m, 0.25);
  const std::string no_outlier_yaml =
      WithoutLine(ProcessingConfigYaml(recording), "  outlier_m: 0.25\n");
  ApplyProcessingConfig(no_outlier_yaml, "old.mcs", &dropping);
  EXPECT_EQ(dropping.ik.outlier_m, 0.0);
  EXPECT_THROW(ParseConfig("ik:\n  outlier_m: -1\n", "test.yaml", ""), InputError);
  // And the model's noise gate: recorded, off where not recorded (the output went out whatever
  // the noise).
  EXPECT_EQ(DefaultConfig().filter.noise_gate_low_px, 2.5);
  EXPECT_EQ(DefaultConfig().filter.noise_gate_high_px, 3.5);
  EXPECT_EQ(DefaultConfig().filter.noise_gate_causal_high_px, 5.0);
  recording.filter.noise_gate_low_px = 1.5;
  Config gated = DefaultConfig();
  ApplyProcessingConfig(ProcessingConfigYaml(recording), "session.mcs", &gated);
  EXPECT_EQ(gated.filter.noise_gate_low_px, 1.5);
  EXPECT_EQ(gated.filter.noise_gate_high_px, 3.5);
  EXPECT_EQ(gated.filter.noise_gate_causal_high_px, 5.0);
  // A session recorded before the causal high end was its own had one high end for every
  // lookahead.
  const std::string one_high_yaml =
      WithoutLine(ProcessingConfigYaml(recording), "  noise_gate_causal_high_px: 5\n");
  Config one_high = DefaultConfig();
  ApplyProcessingConfig(one_high_yaml, "old.mcs", &one_high);
  EXPECT_EQ(one_high.filter.noise_gate_high_px, 3.5);
  EXPECT_EQ(one_high.filter.noise_gate_causal_high_px, 3.5);
  const std::string ungated_yaml = WithoutLine(
      WithoutLine(one_high_yaml, "  noise_gate_low_px: 1.5\n"), "  noise_gate_high_px: 3.5\n");
  ApplyProcessingConfig(ungated_yaml, "old.mcs", &gated);
  EXPECT_EQ(gated.filter.noise_gate_low_px, 0.0);
  EXPECT_EQ(gated.filter.noise_gate_high_px, 0.0);
}

// A filter key of the model's: `by_default` in the embedded default, read, recorded with a
// session and replayed as recorded (0 where a session does not say: it was recorded before
// the key); a negative one is refused by name.
void ExpectModelKeyReadRecordedAndChecked(const std::string& key, double FilterConfig::*field,
                                          double by_default) {
  EXPECT_EQ(DefaultConfig().filter.*field, by_default) << key;
  const std::string line = "  " + key + ": 50\n";
  Config given = ParseConfig("filter:\n  kind: model\n" + line, "test.yaml", "");
  EXPECT_EQ(given.filter.*field, 50.0) << key;
  Config replayed = DefaultConfig();
  ApplyProcessingConfig(ProcessingConfigYaml(given), "session.mcs", &replayed);
  EXPECT_EQ(replayed.filter.*field, 50.0) << key;
  ApplyProcessingConfig(WithoutLine(ProcessingConfigYaml(given), line), "old.mcs", &replayed);
  EXPECT_EQ(replayed.filter.*field, 0.0) << key;
  const std::string e = ErrorOf("filter:\n  " + key + ": -5\n");
  EXPECT_NE(e.find("filter." + key), std::string::npos) << e;
}

// filter.smoothing_ms (67 ms by default) and filter.ensemble_sigma_ms (20 ms).
TEST(Config, TheModelsSmoothingAndBlendAreReadRecordedAndChecked) {
  ExpectModelKeyReadRecordedAndChecked("smoothing_ms", &FilterConfig::smoothing_ms, 67);
  ExpectModelKeyReadRecordedAndChecked("ensemble_sigma_ms", &FilterConfig::ensemble_sigma_ms, 20);
}

TEST(Config, TheNoiseGateNeedsItsHighAboveItsLow) {
  for (const char* yaml : {"filter:\n  noise_gate_low_px: 5\n  noise_gate_high_px: 2\n",
                           "filter:\n  noise_gate_low_px: 3\n  noise_gate_high_px: 3\n"}) {
    const std::string e = ErrorOf(yaml);
    EXPECT_NE(e.find("filter.noise_gate_high_px"), std::string::npos) << e;
    EXPECT_NE(e.find(" px), or both 0"), std::string::npos) << e;
  }
  const std::string e = ErrorOf("filter:\n  noise_gate_low_px: 2.5\n  noise_gate_high_px: 1\n");
  EXPECT_NE(e.find("(2.5 px)"), std::string::npos) << e;
  const Config off = ParseConfig("filter:\n  noise_gate_low_px: 0\n  noise_gate_high_px: 0\n",
                                 "test.yaml", "");
  EXPECT_EQ(off.filter.noise_gate_high_px, 0.0);
  EXPECT_EQ(off.filter.noise_gate_causal_high_px, 0.0);  // one high end given: both
  // The causal high end alone: checked, and named, on its own.
  const Config causal = ParseConfig("filter:\n  noise_gate_causal_high_px: 6\n", "test.yaml", "");
  EXPECT_EQ(causal.filter.noise_gate_high_px, 3.5);
  EXPECT_EQ(causal.filter.noise_gate_causal_high_px, 6.0);
  const std::string below = ErrorOf("filter:\n  noise_gate_causal_high_px: 2\n");
  EXPECT_NE(below.find("filter.noise_gate_causal_high_px"), std::string::npos) << below;
}

TEST(Config, TrackingSeveralPeopleIsReadCheckedAndRecordedForReplay) {
  EXPECT_EQ(DefaultConfig().tracking.max_subjects, 1);  // one person unless asked
  const Config c = ParseConfig("tracking:\n  max_subjects: 3\n  drop_frames: 20\n  gate_m: 0.3\n",
                               "people.yaml", ".");
  EXPECT_EQ(c.tracking.max_subjects, 3);
  EXPECT_EQ(c.tracking.drop_frames, 20);
  EXPECT_EQ(c.tracking.gate_m, 0.3);
  EXPECT_EQ(c.tracking.name_prefix, "subject_");
  std::string e = ErrorOf("tracking:\n  max_subjects: 0\n");
  EXPECT_NE(e.find("tracking.max_subjects"), std::string::npos) << e;
  e = ErrorOf("tracking:\n  max_subjects: 2\n  min_views: 1\n");
  EXPECT_NE(e.find("tracking.min_views"), std::string::npos) << e;
  e = ErrorOf("tracking:\n  max_subjects: 2\n  name_prefix: 'a b'\n");
  EXPECT_NE(e.find("'tracking.name_prefix'"), std::string::npos) << e;
  e = ErrorOf("tracking:\n  max_subjects: 2\n  colour: red\n");
  EXPECT_NE(e.find("tracking.colour"), std::string::npos) << e;
  e = ErrorOf(
      "input:\n  source: bvh\n  bvh:\n    clip: ${MOCAP_DATA}/clips/walk_normal.bvh\n"
      "tracking:\n  max_subjects: 2\n");
  EXPECT_NE(e.find("'tracking.max_subjects': needs camera input"), std::string::npos) << e;
  // A replay tracks as the recording daemon did; sessions of one person carry no tracking.
  Config replay = DefaultConfig();
  EXPECT_EQ(ProcessingConfigYaml(replay).find("tracking"), std::string::npos);
  ApplyProcessingConfig(ProcessingConfigYaml(c), "session.mcs", &replay);
  EXPECT_EQ(replay.tracking.max_subjects, 3);
  EXPECT_EQ(replay.tracking.drop_frames, 20);
  EXPECT_EQ(ProcessingConfigYaml(replay), ProcessingConfigYaml(c));
}

TEST(Config, LocalEndpoints) {
  EXPECT_TRUE(IsLocalEndpoint("tcp://127.0.0.1:5570"));
  EXPECT_TRUE(IsLocalEndpoint("tcp://127.0.0.1:*"));
  EXPECT_TRUE(IsLocalEndpoint("tcp://localhost:5570"));
  EXPECT_TRUE(IsLocalEndpoint("tcp://[::1]:5570"));
  EXPECT_TRUE(IsLocalEndpoint("ipc:///tmp/mocapd"));
  EXPECT_TRUE(IsLocalEndpoint("inproc://frames"));
  EXPECT_FALSE(IsLocalEndpoint("tcp://*:5570"));
  EXPECT_FALSE(IsLocalEndpoint("tcp://0.0.0.0:5570"));
  EXPECT_FALSE(IsLocalEndpoint("tcp://192.168.1.10:5570"));
  EXPECT_FALSE(IsLocalEndpoint("tcp://eth0:5570"));
  EXPECT_FALSE(IsLocalEndpoint("tcp://[::]:5570"));
  EXPECT_FALSE(IsLocalEndpoint("pgm://eth0;239.192.1.1:5555"));
}

}  // namespace
}  // namespace mocap
