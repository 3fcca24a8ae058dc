#pragma once
// The one exception type of the core: a broken precondition or unreadable input.
#include <stdexcept>
#include <string>

namespace btrf {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace btrf
