// mocap: the command line of mocapd (everything but the daemon itself).
#include <iostream>

#include "ik/input_error.h"
#include "service/cli/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"mocap: tools of the mocapd markerless motion capture service"};
  app.set_version_flag("--version", std::string("mocap ") + MOCAP_VERSION);
  app.require_subcommand(1);
  mocap::cli::AddBvhCommands(app);
  mocap::cli::AddClientCommands(app);
  mocap::cli::AddReplayCommands(app);
  mocap::cli::AddCalibCommands(app);
  mocap::cli::AddDenoiseCommands(app);
  mocap::cli::AddProcessCommands(app);
  mocap::cli::AddSessionCommands(app);
  mocap::cli::AddSynthCommands(app);
  mocap::cli::AddIkCommands(app);
  mocap::cli::AddEvalPipelineCommands(app);
  mocap::cli::AddBenchCommands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version: 0. A bad command line: CLI11's message, and 2 (its own codes,
    // 100-115, would read as a failure of the command).
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const mocap::cli::CliExit& e) {
    return e.status;
  } catch (const mocap::InputError& e) {
    std::cerr << "mocap: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "mocap: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
