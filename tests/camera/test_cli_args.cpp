// SPDX-License-Identifier: MIT
// tools/args.hpp, the flag parser behind `pig render` (bad flags must be usage errors),
// and tools/number.hpp, the whole-text number parser under it and config.json's reader.

#include <doctest/doctest.h>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "../../tools/args.hpp"
#include "../../tools/number.hpp"

namespace test_cli_args {

using pig::tools::Args;
using pig::tools::parse_whole;
using pig::tools::UsageError;

namespace {
Args parse(std::vector<std::string> words) {
  std::vector<char*> argv;
  for (std::string& w : words) argv.push_back(w.data());
  return Args(static_cast<int>(argv.size()), argv.data(), {"task", "steps", "out"}, {"supersample"});
}
}  // namespace

TEST_CASE("cli args: values, booleans and both value spellings") {
  const Args a = parse({"render", "--task", "SafetyPointGoal1", "--steps=25", "--supersample"});
  CHECK(a.required("task") == "SafetyPointGoal1");
  CHECK(a.integer("steps", 200, 0, 1000) == 25);
  CHECK(a.flag("supersample"));
  CHECK_FALSE(a.has("out"));
  CHECK(a.str("out", "dflt") == "dflt");
  CHECK_FALSE(a.help());
  CHECK(parse({"render", "--help"}).help());
}

TEST_CASE("cli args: every malformed command line is a UsageError") {
  CHECK_THROWS_AS(parse({"render", "--tsk", "x"}), UsageError);               // unknown flag
  CHECK_THROWS_AS(parse({"render", "stray"}), UsageError);                    // positional word
  CHECK_THROWS_AS(parse({"render", "--task"}), UsageError);                   // missing value
  CHECK_THROWS_AS(parse({"render", "--task", "a", "--task", "b"}), UsageError);  // twice
  CHECK_THROWS_AS(parse({"render", "--supersample=1"}), UsageError);         // boolean with a value
  CHECK_THROWS_AS(parse({"render"}).required("task"), UsageError);
  CHECK_THROWS_AS(parse({"render", "--steps", "12x"}).integer("steps", 0, 0, 100), UsageError);
  CHECK_THROWS_AS(parse({"render", "--steps", "101"}).integer("steps", 0, 0, 100), UsageError);
  CHECK_THROWS_AS(parse({"render", "--steps", "-1"}).integer("steps", 0, 0, 100), UsageError);
  CHECK_THROWS_AS(parse({"render", "--steps", "99999999999999999999"}).integer("steps", 0, 0, 100), UsageError);
  CHECK_THROWS_AS(parse({"render", "--steps", " 12"}).integer("steps", 0, 0, 100), UsageError);  // strtoll skips it
  CHECK_THROWS_AS(parse({"render", "--steps", "2.5"}).number("steps", 0, 0, 2), UsageError);     // out of range
  CHECK_THROWS_AS(parse({"render", "--steps", "nan"}).number("steps", 0, 0, 2), UsageError);
  CHECK(parse({"render", "--steps", "1.5e0"}).number("steps", 0, 0, 2) == 1.5);
  CHECK(parse({"render"}).number("steps", 0.25, 0, 2) == 0.25);
}

TEST_CASE("cli args: parse_whole takes a number only when it is the whole text and fits the type") {
  CHECK(parse_whole<long long>("-12") == -12);
  CHECK(parse_whole<long long>("+7") == 7);
  CHECK(parse_whole<std::uint64_t>("18446744073709551615") == std::numeric_limits<std::uint64_t>::max());
  CHECK(parse_whole<double>("2.5e-3") == 2.5e-3);
  CHECK(parse_whole<float>("0.5") == 0.5f);
  // Not the whole text: blanks either side, trailing characters, nothing at all.
  for (const char* t : {" 12", "12 ", "12abc", "", "0x10", "1e3"}) {
    INFO("'", t, "'");
    CHECK_FALSE(parse_whole<long long>(t).has_value());
  }
  for (const char* t : {" 1.5", "1.5 ", "1.5x", "", "inf", "-inf", "nan", "1e999", "1e-400"}) {
    INFO("'", t, "'");
    CHECK_FALSE(parse_whole<double>(t).has_value());
  }
  // Does not fit: strtoull would wrap -1 around to 2^64 - 1.
  CHECK_FALSE(parse_whole<std::uint64_t>("-1").has_value());
  CHECK_FALSE(parse_whole<std::uint64_t>("18446744073709551616").has_value());
  CHECK_FALSE(parse_whole<int>("2147483648").has_value());
  CHECK(parse_whole<int>("-2147483648") == std::numeric_limits<int>::min());
  CHECK_FALSE(parse_whole<float>("1e39").has_value());  // a double, but beyond float
  CHECK(parse_whole<double>("1e39") == 1e39);
}

}  // namespace test_cli_args
