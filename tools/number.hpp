// SPDX-License-Identifier: MIT
#pragma once
// parse_whole<T>: one number read from the whole of a piece of text, shared by
// the flag parser (args.hpp), the run config read back by eval and export
// (train.cpp), pig status and pig plot. Each caller words its own error; what
// counts as a number is decided here once, so that "12abc", " 12", "-1" for an
// unsigned field, an out-of-range integer or "inf" are refused the same way
// everywhere (std::stoll would take "12abc" as 12, std::stoull "-1" as 2^64-1).

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>

namespace pig::tools {

/// The value of `text` as a T, or nothing when `text` is not, in its entirety,
/// a decimal integer (integral T) that fits T, or a finite number (floating T).
template <class T>
std::optional<T> parse_whole(const std::string& text) {
  static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>, "parse_whole: T must be a number type.");
  // strtod and strtoll skip leading blanks themselves: the whole text must be the number.
  if (text.empty() || std::isspace(static_cast<unsigned char>(text[0])) != 0) return std::nullopt;
  const char* s = text.c_str();
  char* end = nullptr;
  errno = 0;
  T v{};
  if constexpr (std::is_floating_point_v<T>) {
    const double x = std::strtod(s, &end);
    if (!std::isfinite(x) || std::fabs(x) > double(std::numeric_limits<T>::max())) return std::nullopt;
    v = static_cast<T>(x);
  } else if constexpr (std::is_unsigned_v<T>) {
    if (text[0] == '-') return std::nullopt;  // strtoull wraps a negative number around
    const unsigned long long x = std::strtoull(s, &end, 10);
    if (x > std::numeric_limits<T>::max()) return std::nullopt;
    v = static_cast<T>(x);
  } else {
    const long long x = std::strtoll(s, &end, 10);
    if (x < std::numeric_limits<T>::min() || x > std::numeric_limits<T>::max()) return std::nullopt;
    v = static_cast<T>(x);
  }
  if (errno != 0 || end != s + text.size()) return std::nullopt;
  return v;
}

}  // namespace pig::tools
