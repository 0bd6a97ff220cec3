// SPDX-License-Identifier: MIT
// tools/sha256.hpp and tools/segments.hpp: the digest `pig train` records of the
// binary that wrote each part of a run, and the segments.jsonl line around it.
// The expected digests are FIPS 180-2's published examples and, for the padding
// boundaries, Python's hashlib (an independent implementation).

#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "../../tools/segments.hpp"
#include "../../tools/sha256.hpp"

namespace test_cli_segments {

using pig::tools::Sha256;

namespace {
std::string digest(const std::string& msg, std::size_t piece) {
  Sha256 s;
  for (std::size_t i = 0; i < msg.size(); i += piece) s.update(msg.data() + i, std::min(piece, msg.size() - i));
  return s.hex();
}

std::string data_dir() {
  const std::string d = std::string(PIG_TEST_DATA_DIR) + "/segments";
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

TEST_CASE("sha256: FIPS 180-2 examples, fed whole and in pieces") {
  const std::string two_blocks = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  for (const std::size_t piece : {std::size_t(1), std::size_t(7), std::size_t(64), std::size_t(1000)}) {
    CAPTURE(piece);
    CHECK(digest("", piece) == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
    CHECK(digest("abc", piece) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    CHECK(digest(two_blocks, piece) == "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  }
  CHECK(digest(std::string(1000000, 'a'), 4099) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST_CASE("sha256: messages around the padding boundaries (55, 56, 63, 64, 119 bytes)") {
  // 55 bytes leave room for the 0x80 and the length in one block; 56 do not.
  CHECK(digest(std::string(55, 'x'), 55) == "d5e285683cd4efc02d021a5c62014694958901005d6f71e89e0989fac77e4072");
  CHECK(digest(std::string(56, 'x'), 3) == "04c26261370ee7541549d16dee320c723e3fd14671e66a099afe0a377c16888e");
  CHECK(digest(std::string(63, 'x'), 63) == "75220b47218278e656f2013bb8f0c455a25eaf01e86c64924e9d48d89776d6f2");
  CHECK(digest(std::string(64, 'x'), 64) == "7ce100971f64e7001e8fe5a51973ecdfe1ced42befe7ee8d5fd6219506b5393c");
  CHECK(digest(std::string(119, 'x'), 17) == "000b48d4edf0fa7bee3c6236ecd2785baa5db4eeb8bb54341b029e0d9fa5fb0c");
}

TEST_CASE("sha256: of a file, and a clear error for one that cannot be opened") {
  const std::string path = data_dir() + "/abc.bin";
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << "abc";
  }
  std::uint64_t bytes = 0;
  CHECK(pig::tools::sha256_of_file(path, &bytes) == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(bytes == 3);
  const std::string missing = data_dir() + "/no-such-file";
  CHECK_THROWS_WITH_AS(pig::tools::sha256_of_file(missing), doctest::Contains(missing.c_str()), pig::Error);
}

TEST_CASE("segments: one JSON line naming the binary by its link target, size and digest") {
  const std::string dir = data_dir();
  const std::string target = dir + "/fake \"binary\"", link = dir + "/exe";
  {
    std::ofstream f(target, std::ios::binary | std::ios::trunc);
    f << "abc";
  }
  std::filesystem::remove(link);
  std::filesystem::create_symlink(target, link);
  const std::string line = pig::tools::segment_line(27684, 2963, true, 3, link);
  CAPTURE(line);
  CHECK(line.back() == '\n');
  CHECK(line.find('\n') == line.size() - 1);
  CHECK(line.rfind("{\"from_step\": 27684, \"updates\": 2963, \"resumed\": true, \"threads\": 3, ", 0) == 0);
  // The quotes in the path are escaped, so the line stays one JSON object.
  CHECK(line.find("\"binary\": \"" + dir + "/fake \\\"binary\\\"\"") != std::string::npos);
  CHECK(line.find("\"binary_bytes\": 3,") != std::string::npos);
  CHECK(line.find("\"binary_sha256\": \"ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad\"") !=
        std::string::npos);
  CHECK(line.find("\"started_utc\": \"20") != std::string::npos);

  // No readable image (a platform without /proc): listed, with the binary unknown.
  const std::string none = pig::tools::segment_line(0, 0, false, 1, dir + "/no-such-exe");
  CHECK(none.find("\"resumed\": false, \"threads\": 1, \"binary\": null, \"binary_bytes\": null, "
                  "\"binary_sha256\": null") != std::string::npos);
}

TEST_CASE("segments: append_segment adds a line and keeps the ones before") {
  const std::string dir = data_dir() + "/run";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  pig::tools::append_segment(dir, 0, 0, false);
  pig::tools::append_segment(dir, 1200, 292, true, 2);
  std::ifstream f(dir + "/segments.jsonl");
  std::string first, second, extra;
  REQUIRE(std::getline(f, first));
  REQUIRE(std::getline(f, second));
  CHECK_FALSE(std::getline(f, extra));
  CHECK(first.rfind("{\"from_step\": 0, \"updates\": 0, \"resumed\": false, ", 0) == 0);
  CHECK(second.rfind("{\"from_step\": 1200, \"updates\": 292, \"resumed\": true, \"threads\": 2, ", 0) == 0);
  CHECK_THROWS_WITH_AS(pig::tools::append_segment(dir + "/missing", 0, 0, false), doctest::Contains("segments.jsonl"),
                       pig::Error);
}

}  // namespace test_cli_segments
