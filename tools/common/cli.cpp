#include "common/cli.h"

#include <cmath>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "btrf/util/allocator.h"

namespace btrf {
namespace cli {

Flags::Flags(int argc, char** argv, const std::set<std::string>& known, const std::set<std::string>& booleans) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--", 0) != 0) throw std::invalid_argument("unexpected argument '" + arg + "' (flags are --name)");
    std::string name = arg.substr(2);
    std::string value;
    const auto eq = name.find('=');
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (!known.count(name)) throw std::invalid_argument("unknown flag --" + name + " (see --help)");
    if (booleans.count(name)) {
      value = "1";
    } else if (eq == std::string::npos) {
      if (i + 1 >= argc) throw std::invalid_argument("flag --" + name + " needs a value");
      value = argv[++i];
    }
    values_[name] = value;
    all_[name].push_back(value);
  }
}

std::vector<std::string> Flags::all(const std::string& name) const {
  auto it = all_.find(name);
  return it == all_.end() ? std::vector<std::string>{} : it->second;
}

std::string Flags::str(const std::string& name, const std::string& fallback) const {
  auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

std::string Flags::required(const std::string& name) const {
  if (!has(name)) throw std::invalid_argument("missing required flag --" + name);
  return str(name);
}

int Flags::integer(const std::string& name, int fallback) const {
  if (!has(name)) return fallback;
  const std::string v = str(name);
  size_t used = 0;
  long long x = 0;
  try {
    x = std::stoll(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || v.empty() || x < -2147483647LL || x > 2147483647LL)
    throw std::invalid_argument("--" + name + " needs an integer, got '" + v + "'");
  return static_cast<int>(x);
}

double Flags::number(const std::string& name, double fallback) const {
  if (!has(name)) return fallback;
  const std::string v = str(name);
  size_t used = 0;
  double x = 0;
  try {
    x = std::stod(v, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != v.size() || v.empty() || !std::isfinite(x))
    throw std::invalid_argument("--" + name + " needs a number, got '" + v + "'");
  return x;
}

std::vector<int> Flags::integers(const std::string& name, const std::vector<int>& fallback) const {
  if (!has(name)) return fallback;
  std::vector<int> out;
  std::stringstream ss(str(name));
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t used = 0;
    int x = 0;
    try {
      x = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || item.empty())
      throw std::invalid_argument("--" + name + " needs comma-separated integers, got '" + str(name) + "'");
    out.push_back(x);
  }
  if (out.empty()) throw std::invalid_argument("--" + name + " is empty");
  return out;
}

int guardedMain(const char* tool, int (*main_body)(int, char**), int argc, char** argv) {
  configureAllocator();  // before any thread starts (btrf/util/allocator.h)
  try {
    return main_body(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << tool << ": error: " << e.what() << std::endl;
    return 1;
  }
}

}  // namespace cli
}  // namespace btrf
