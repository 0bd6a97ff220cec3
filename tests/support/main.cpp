// SPDX-License-Identifier: MIT
// The one doctest main, compiled once and linked into every test area binary.
//
// ctest runs each TEST_CASE as `<area binary> --test-case=<name>`. doctest
// reports success when a filter selects no test case at all, so a name that
// the filter cannot spell (a ';' is a list separator to CMake and cuts the
// name short) would pass without running. This main fails such a run instead.

#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include <cstdio>

namespace {

/// Counts the test cases that started (a listener: it prints nothing).
struct StartedCounter : doctest::IReporter {
  static inline int started = 0;
  explicit StartedCounter(const doctest::ContextOptions&) {}
  void report_query(const doctest::QueryData&) override {}
  void test_run_start() override {}
  void test_run_end(const doctest::TestRunStats&) override {}
  void test_case_start(const doctest::TestCaseData&) override { ++started; }
  void test_case_reenter(const doctest::TestCaseData&) override {}
  void test_case_end(const doctest::CurrentTestCaseStats&) override {}
  void test_case_exception(const doctest::TestCaseException&) override {}
  void subcase_start(const doctest::SubcaseSignature&) override {}
  void subcase_end() override {}
  void log_assert(const doctest::AssertData&) override {}
  void log_message(const doctest::MessageData&) override {}
  void test_case_skipped(const doctest::TestCaseData&) override {}
};
REGISTER_LISTENER("started_counter", 1, StartedCounter);

}  // namespace

int main(int argc, char** argv) {
  doctest::Context ctx(argc, argv);
  const int rc = ctx.run();
  if (ctx.shouldExit()) return rc;  // --help, --list-test-cases and other queries
  if (rc == 0 && StartedCounter::started == 0) {
    std::fprintf(stderr, "no test case ran: the filter matched none (is the name cut short by a ';'?)\n");
    return 1;
  }
  return rc;
}
