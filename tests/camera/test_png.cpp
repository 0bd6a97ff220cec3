// SPDX-License-Identifier: MIT
// png.hpp: write/read round trips, errors naming the path, contact sheets.

#include <doctest/doctest.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <utility>
#include <string>
#include <vector>

#include "pig/env/png.hpp"

namespace test_png {

using namespace pig::env;

namespace {

std::string data_path(const std::string& name) { return std::string(PIG_TEST_DATA_DIR) + "/" + name; }

bool exists(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return f.good();
}

std::vector<std::uint8_t> pattern(int w, int h) {
  std::vector<std::uint8_t> v(static_cast<std::size_t>(w) * h * 3);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<std::uint8_t>((i * 37 + i / 7) & 0xff);
  return v;
}

std::string error_of(const std::string& path) {
  try {
    (void)read_png(path);
  } catch (const pig::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("png: write then read back gives identical pixels") {
  for (auto [w, h] : {std::pair{64, 64}, std::pair{17, 5}, std::pair{1, 1}}) {
    const std::vector<std::uint8_t> px = pattern(w, h);
    const std::string path = data_path("roundtrip_" + std::to_string(w) + "x" + std::to_string(h) + ".png");
    write_png(path, px.data(), w, h);
    CHECK_FALSE(exists(path + ".tmp"));
    const Image img = read_png(path);
    CHECK(img.width == w);
    CHECK(img.height == h);
    CHECK(img.rgb == px);
  }
  // The file starts with the PNG signature.
  std::ifstream f(data_path("roundtrip_1x1.png"), std::ios::binary);
  unsigned char sig[8] = {};
  f.read(reinterpret_cast<char*>(sig), 8);
  CHECK(sig[0] == 0x89);
  CHECK(sig[1] == 'P');
  CHECK(sig[2] == 'N');
  CHECK(sig[3] == 'G');
}

TEST_CASE("png: missing and corrupt files throw pig::Error naming the path") {
  const std::string missing = data_path("does_not_exist.png");
  std::remove(missing.c_str());
  const std::string e1 = error_of(missing);
  CHECK(e1.find(missing) != std::string::npos);

  // Not a PNG at all.
  const std::string junk = data_path("junk.png");
  {
    std::ofstream f(junk, std::ios::binary);
    f << "definitely not a png file, just text";
  }
  const std::string e2 = error_of(junk);
  CHECK(e2.find(junk) != std::string::npos);

  // A real PNG cut in half: the signature is fine, the data is not.
  const std::vector<std::uint8_t> px = pattern(32, 32);
  const std::string good = data_path("to_truncate.png");
  write_png(good, px.data(), 32, 32);
  std::ifstream in(good, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string cut = data_path("truncated.png");
  {
    std::ofstream f(cut, std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  const std::string e3 = error_of(cut);
  CHECK(e3.find(cut) != std::string::npos);

  // A flipped byte inside the image data fails the CRC.
  const std::string flipped = data_path("flipped.png");
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x5a);
  {
    std::ofstream f(flipped, std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  }
  CHECK(error_of(flipped).find(flipped) != std::string::npos);
}

TEST_CASE("png: writing into a missing directory throws and leaves nothing") {
  const std::vector<std::uint8_t> px = pattern(4, 4);
  const std::string path = data_path("no_such_dir/frame.png");
  std::string msg;
  try {
    write_png(path, px.data(), 4, 4);
  } catch (const pig::Error& e) {
    msg = e.what();
  }
  CHECK(msg.find("no_such_dir/frame.png") != std::string::npos);
  CHECK_FALSE(exists(path));
  CHECK_THROWS_AS(write_png(data_path("zero.png"), px.data(), 0, 4), pig::Error);
}

TEST_CASE("png: rewriting a file replaces it atomically") {
  const std::string path = data_path("rewrite.png");
  std::vector<std::uint8_t> a(8 * 8 * 3, 10), b(8 * 8 * 3, 200);
  write_png(path, a.data(), 8, 8);
  write_png(path, b.data(), 8, 8);
  CHECK(read_png(path).rgb == b);
  CHECK_FALSE(exists(path + ".tmp"));
}

TEST_CASE("png: contact sheet tiles frames in reading order") {
  // Five 3x2 frames, each filled with its index; 2 columns, gap 1.
  const int w = 3, h = 2, n = 5;
  std::vector<std::uint8_t> frames(static_cast<std::size_t>(n) * w * h * 3);
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < w * h * 3; ++i) frames[static_cast<std::size_t>(k * w * h * 3 + i)] = static_cast<std::uint8_t>(100 + k);
  const std::uint8_t gap[3] = {1, 2, 3};
  const Image sheet = contact_sheet(frames.data(), n, w, h, 2, 1, gap);
  // 2 columns: width 2*3 + 3*1 = 9; 3 rows: height 3*2 + 4*1 = 10.
  CHECK(sheet.width == 9);
  CHECK(sheet.height == 10);
  auto at = [&](int x, int y, int ch) { return sheet.rgb[(static_cast<std::size_t>(y) * 9 + x) * 3 + ch]; };
  CHECK(at(0, 0, 0) == 1);
  CHECK(at(0, 0, 2) == 3);
  CHECK(at(1, 1, 0) == 100);  // frame 0 at (1,1)
  CHECK(at(5, 1, 0) == 101);  // frame 1 at (1 + 3 + 1, 1)
  CHECK(at(1, 4, 0) == 102);  // frame 2 at row 1: y = 1 + 2 + 1
  CHECK(at(1, 7, 0) == 104);  // frame 4 at row 2: y = 1 + 2*(2 + 1)
  CHECK(at(5, 7, 0) == 1);    // the empty slot keeps the gap colour
  CHECK_THROWS_AS(contact_sheet(frames.data(), 0, w, h, 2), pig::Error);
}

}  // namespace test_png
