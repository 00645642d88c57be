// Subcommand groups of the `mocap` command line. Each Add*Commands registers its
// subcommands on `app`; a subcommand's callback throws CliExit to end with a status.
#pragma once

#include <CLI/CLI.hpp>
#include <stdexcept>

namespace mocap::cli {

// Ends the program with `status` after the subcommand printed what it had to say.
struct CliExit {
  int status;
};

void AddBvhCommands(CLI::App& app);
void AddClientCommands(CLI::App& app);

}  // namespace mocap::cli
