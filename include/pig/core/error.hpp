// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// The one error type the library throws, and the check macro that raises it.
///
/// Library code never calls exit() or abort() on bad input: a caller embedding
/// pig in a controller must be able to recover. Every message names what was
/// wrong (which argument, which file, which value).

#include <sstream>
#include <stdexcept>
#include <string>

namespace pig {

/// Thrown for bad input: non-finite values, wrong shapes, corrupt files, bad flags.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

namespace detail {
template <class... Args>
[[noreturn]] inline void raise(const Args&... args) {
  std::ostringstream os;
  (os << ... << args);
  throw Error(os.str());
}
}  // namespace detail

}  // namespace pig

/// PIG_CHECK(cond, message parts...): throw pig::Error with the streamed message
/// when cond is false. Kept on in release builds: it guards user input, not
/// internal invariants.
#define PIG_CHECK(cond, ...)                 \
  do {                                       \
    if (!(cond)) ::pig::detail::raise(__VA_ARGS__); \
  } while (0)
