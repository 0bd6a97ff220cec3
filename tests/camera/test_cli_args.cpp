// SPDX-License-Identifier: MIT
// tools/args.hpp, the flag parser behind `pig render` (bad flags must be usage errors).

#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "../../tools/args.hpp"

namespace test_cli_args {

using pig::tools::Args;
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
}

}  // namespace test_cli_args
