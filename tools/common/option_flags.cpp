#include "common/option_flags.h"

#include <map>
#include <sstream>
#include <utility>

#include "btrf/error.h"

namespace btrf {
namespace cli {
namespace {

// Older flag -> the row it sets for an RGB-D model and for an RGB model ("": does not apply).
const std::map<std::string, std::pair<std::string, std::string>>& aliases() {
  static const std::map<std::string, std::pair<std::string, std::string>> a = {
      {"max-leaves", {"max_leaves", "rgb_max_leaves"}},
      {"pixels", {"num_pixels", ""}},
      {"hypotheses", {"num_hypotheses", "rgb_num_hypotheses"}},
      {"inlier-threshold", {"inlier_threshold_m", ""}},
      {"refine-thresholds", {"refine_thresholds_m", ""}},
      {"dc-weight", {"descriptor_dc_weight", ""}},
      {"reprojection-threshold", {"", "reprojection_threshold_px"}},
      {"max-distance", {"", "max_descriptor_distance"}},
  };
  return a;
}

std::vector<double> parseList(const std::string& flag, const std::string& text) {
  std::vector<double> out;
  std::stringstream list(text);
  for (std::string item; std::getline(list, item, ',');) {
    size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || item.empty()) throw Error("--" + flag + ": '" + text + "' is not a list of numbers");
    out.push_back(v);
  }
  return out;
}

void setFromFlag(const Flags& flags, const std::string& flag, const OptionSpec& spec, PipelineOptions* o) {
  if (spec.type == OptionType::kDoubleList) {
    setList(spec, parseList(flag, flags.str(flag)), o);
    return;
  }
  try {
    setNumeric(spec, flags.number(flag, 0.0), o);
  } catch (const Error& e) {
    throw Error("--" + flag + ": " + e.what());
  }
}

}  // namespace

std::set<std::string> optionFlagNames() {
  std::set<std::string> names;
  for (const OptionSpec& s : optionsTable()) names.insert(s.flag().substr(2));
  for (const auto& a : aliases()) names.insert(a.first);
  return names;
}

void applyOptionFlags(const Flags& flags, ModelKind kind, PipelineOptions* options,
                      const std::set<std::string>& skip) {
  const char* model = kind == ModelKind::kRgb ? "an RGB model" : "an RGB-D model";
  for (const auto& a : aliases()) {
    if (!flags.has(a.first) || skip.count(a.first)) continue;
    const std::string& row = kind == ModelKind::kRgb ? a.second.second : a.second.first;
    if (row.empty()) throw Error("--" + a.first + " does not apply to " + model);
    setFromFlag(flags, a.first, *findOption(row), options);
  }
  for (const OptionSpec& s : optionsTable()) {
    const std::string flag = s.flag().substr(2);
    if (aliases().count(flag) || !flags.has(flag) || skip.count(flag)) continue;
    if (!s.appliesTo(kind)) throw Error("--" + flag + " does not apply to " + model);
    setFromFlag(flags, flag, s, options);
  }
  try {
    options->validate();
  } catch (const Error& e) {
    throw Error(std::string("invalid options: ") + e.what());
  }
}

std::string optionFlagsHelp() {
  const PipelineOptions defaults;
  std::ostringstream out;
  for (const OptionSpec& s : optionsTable()) {
    std::string unit = *s.unit ? std::string(", ") + s.unit : std::string();
    out << "  " << s.flag() << " (" << formatValue(s, defaults) << unit << ")  " << s.doc << "\n";
  }
  return out.str();
}

}  // namespace cli
}  // namespace btrf
