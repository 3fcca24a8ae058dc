#pragma once
// Named command-line flags: `--name value` or `--name` (boolean). Unknown flags are errors.
#include <map>
#include <set>
#include <string>
#include <vector>

namespace btrf {
namespace cli {

class Flags {
 public:
  // known: flag names without dashes; booleans: those that take no value. Throws std::invalid_argument.
  Flags(int argc, char** argv, const std::set<std::string>& known, const std::set<std::string>& booleans);
  bool has(const std::string& name) const { return values_.count(name) > 0; }
  std::string str(const std::string& name, const std::string& fallback = "") const;
  std::string required(const std::string& name) const;
  int integer(const std::string& name, int fallback) const;
  double number(const std::string& name, double fallback) const;
  std::vector<int> integers(const std::string& name, const std::vector<int>& fallback) const;  // "1,2,4"
  // Every value of a flag given more than once, in order (str gives the last).
  std::vector<std::string> all(const std::string& name) const;

 private:
  std::map<std::string, std::string> values_;
  std::map<std::string, std::vector<std::string>> all_;
};

// Runs main_body, turning exceptions into "TOOL: error: message" on stderr and exit status 1.
int guardedMain(const char* tool, int (*main_body)(int, char**), int argc, char** argv);

}  // namespace cli
}  // namespace btrf
