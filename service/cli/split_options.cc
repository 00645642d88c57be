#include "service/cli/split_options.h"

#include "ik/input_error.h"

namespace mocap::cli {

SplitScheme SplitArgs::Scheme() const {
  SplitScheme scheme;
  const auto parsed = ParseSplitRule(rule);
  if (!parsed) throw InputError("--split-by", "unknown rule '" + rule + "' (style, file)");
  scheme.rule = *parsed;
  scheme.held_out_styles = held_out_styles;
  for (const std::string& style : held_out_styles) {
    if (style.empty() || style.find_first_of("/ .") != std::string::npos)
      throw InputError("--held-out-styles",
                       "'" + style + "' is not a style (e.g. dataset-1_proud, or proud)");
  }
  if (scheme.rule == SplitRule::kStyle && held_out_styles.empty())
    throw InputError("--held-out-styles", "empty: --split-by style needs at least one style");
  return scheme;
}

void AddSplitOptions(CLI::App* sub, SplitArgs* args) {
  sub->add_option("--split-by", args->rule,
                  "style: dev is every file of the held-out styles (what a model never saw), test "
                  "the file hash's share of the other styles; file: the file hash alone (0 dev, 1 "
                  "test, else train). Names <set>_<motion>_<style>_<take>.bvh carry the style; "
                  "other names fall back to the hash (docs/denoiser.md)")
      ->capture_default_str();
  sub->add_option("--held-out-styles", args->held_out_styles,
                  "styles held out for dev with --split-by style, as <set>_<style> or a bare "
                  "style (every set)")
      ->delimiter(',')
      ->capture_default_str();
}

}  // namespace mocap::cli
