// --split-by and --held-out-styles: how every command that splits a folder of clips into
// train, dev and test chooses the split (denoise/dataset.h, SplitScheme).
#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "denoise/dataset.h"

namespace mocap::cli {

struct SplitArgs {
  std::string rule = "style";
  std::vector<std::string> held_out_styles = SplitScheme::DefaultHeldOutStyles();

  // Throws InputError naming the option when a value is not usable.
  SplitScheme Scheme() const;
};

void AddSplitOptions(CLI::App* sub, SplitArgs* args);

}  // namespace mocap::cli
