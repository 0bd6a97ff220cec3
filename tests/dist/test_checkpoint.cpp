// SPDX-License-Identifier: MIT
// Checkpoint: bit-exact round trip of parameters, Adam state, EMA, RNG and
// counters; every corruption rejected with its own message, destination untouched.

#include <doctest/doctest.h>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "dist_test_util.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/io/checkpoint.hpp"

namespace test_checkpoint {

namespace {

template <int Cols>
struct Model {
  using Scalar = float;
  pig::Tensor<float, 3, Cols> w;  // (3, Cols)
  pig::Tensor<float, 4> b;        // (4)
  template <class F>
  void each(F&& f) {
    f("w", w);
    f("b", b);
  }
};

/// Everything a training run would save, with one Checkpoint description.
template <int Cols>
struct Run {
  pig::Bound<Model<Cols>> params;
  pig::AdamGroup<Model<Cols>> opt{"model"};
  pig::Ema<Model<Cols>> slow;
  pig::Rng rng{0};
  std::int64_t step = 0;
  pig::Checkpoint ck;
  Run() { ck.add("params", params).add("opt", opt).add("slow", slow).add("rng", rng).add_value("step", step); }

  void randomize(std::uint64_t seed) {
    // Tensor values only: buffer padding stays zero, as TensorBuffer promises.
    auto fill = [&](pig::TensorBuffer<float>& b, std::uint64_t s) {
      for (const pig::TensorInfo& t : b.tensors()) {
        Eigen::Map<Eigen::VectorXf> v(b.data() + t.offset, static_cast<Eigen::Index>(t.rows) * t.cols);
        pig::test::fill_uniform(v, s++);
      }
    };
    fill(params.buffer, seed);
    fill(opt.m().buffer, seed + 1);
    fill(opt.v().buffer, seed + 2);
    fill(slow.slow().buffer, seed + 3);
    opt.steps() = static_cast<std::int64_t>(seed) * 7;
    slow.updates() = static_cast<std::int64_t>(seed) * 3;
    rng.reseed(seed);
    rng.normal();  // leave a spare normal in the state
    step = static_cast<std::int64_t>(seed) + 1000;
  }

  /// All state as bytes, for "unchanged" and "bit-exact" comparisons.
  std::vector<unsigned char> snapshot() const {
    std::vector<unsigned char> s;
    auto put = [&](const void* p, std::size_t n) {
      const auto* c = static_cast<const unsigned char*>(p);
      s.insert(s.end(), c, c + n);
    };
    put(params.buffer.data(), params.buffer.size() * sizeof(float));
    put(opt.m().buffer.data(), opt.m().buffer.size() * sizeof(float));
    put(opt.v().buffer.data(), opt.v().buffer.size() * sizeof(float));
    put(slow.slow().buffer.data(), slow.slow().buffer.size() * sizeof(float));
    const std::int64_t n[3] = {opt.steps(), slow.updates(), step};
    put(n, sizeof n);
    const pig::Rng::State st = rng.state();
    put(&st, sizeof st);
    return s;
  }
};

std::string path_of(const char* name) { return std::string(PIG_TEST_DATA_DIR) + "/" + name; }

std::vector<char> read_all(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(f), {});
}
void write_all(const std::string& p, const std::vector<char>& d) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(d.data(), static_cast<std::streamsize>(d.size()));
}

/// Loads `path` into a run filled from `seed`, expects a pig::Error containing
/// `needle` and the path, and that the run is byte-for-byte unchanged.
void expect_rejected(const std::string& path, const std::string& needle) {
  Run<4> dst;
  dst.randomize(99);
  const std::vector<unsigned char> before = dst.snapshot();
  std::string msg;
  try {
    dst.ck.load(path);
  } catch (const pig::Error& e) {
    msg = e.what();
  }
  INFO("message: " << msg);
  CHECK(msg.find(needle) != std::string::npos);
  CHECK(msg.find(path) != std::string::npos);
  CHECK(dst.snapshot() == before);
}

}  // namespace

TEST_CASE("checkpoint: round trip is bit-exact and the RNG stream continues") {
  const std::string path = path_of("roundtrip.ckpt");
  Run<4> src;
  src.randomize(5);
  src.ck.save(path);
  CHECK(std::fopen((path + ".tmp").c_str(), "rb") == nullptr);  // the temporary was renamed away

  Run<4> dst;
  dst.randomize(6);
  REQUIRE(dst.snapshot() != src.snapshot());
  dst.ck.load(path);
  CHECK(dst.snapshot() == src.snapshot());
  CHECK(dst.opt.steps() == 35);
  CHECK(dst.step == 1005);
  for (int i = 0; i < 10; ++i) CHECK(dst.rng.normal() == src.rng.normal());
  CHECK(dst.ck.shape_hash() == src.ck.shape_hash());
  Run<5> other;
  CHECK(other.ck.shape_hash() != src.ck.shape_hash());
}

TEST_CASE("checkpoint: each corruption is rejected with its own message") {
  const std::string good = path_of("good.ckpt");
  Run<4> src;
  src.randomize(7);
  src.ck.save(good);
  const std::vector<char> bytes = read_all(good);
  REQUIRE(bytes.size() > 100);

  SUBCASE("missing file") { expect_rejected(path_of("does_not_exist.ckpt"), "file not found"); }
  SUBCASE("flipped payload byte") {
    std::vector<char> d = bytes;
    d[d.size() - 30] ^= 0x10;  // inside the payload, before the checksum
    write_all(path_of("flipped.ckpt"), d);
    expect_rejected(path_of("flipped.ckpt"), "checksum mismatch");
  }
  SUBCASE("truncated") {
    std::vector<char> d(bytes.begin(), bytes.end() - 13);
    write_all(path_of("truncated.ckpt"), d);
    expect_rejected(path_of("truncated.ckpt"), "truncated");
    std::vector<char> tiny(bytes.begin(), bytes.begin() + 20);
    write_all(path_of("tiny.ckpt"), tiny);
    expect_rejected(path_of("tiny.ckpt"), "truncated");
  }
  SUBCASE("trailing bytes") {
    std::vector<char> d = bytes;
    d.push_back(0);
    write_all(path_of("trailing.ckpt"), d);
    expect_rejected(path_of("trailing.ckpt"), "trailing bytes");
  }
  SUBCASE("changed magic") {
    std::vector<char> d = bytes;
    d[0] = 'X';
    write_all(path_of("magic.ckpt"), d);
    expect_rejected(path_of("magic.ckpt"), "bad magic");
  }
  SUBCASE("changed version") {
    std::vector<char> d = bytes;
    d[8] = 7;  // u32 version at offset 8
    write_all(path_of("version.ckpt"), d);
    expect_rejected(path_of("version.ckpt"), "unsupported format version 7");
  }
  SUBCASE("model A saved, model B of another shape loaded") {
    Run<5> wide;
    wide.randomize(8);
    wide.ck.save(path_of("wide.ckpt"));
    expect_rejected(path_of("wide.ckpt"), "shape mismatch: tensor 'params/w' is 3x5 in the file but 3x4 here");
  }
  SUBCASE("a different section list") {
    Run<4> more;
    int extra = 3;
    more.ck.add_value("extra", extra);
    more.ck.save(path_of("extra.ckpt"));
    expect_rejected(path_of("extra.ckpt"), "more sections");
  }
}

namespace {
struct DoubleSet {
  using Scalar = double;
  pig::Tensor<double, 2, 3> w;
  template <class F>
  void each(F&& f) {
    f("w", w);
  }
};
struct FloatSet {
  using Scalar = float;
  pig::Tensor<float, 2, 3> w;
  template <class F>
  void each(F&& f) {
    f("w", w);
  }
};
}  // namespace

TEST_CASE("checkpoint: double tensors round trip, scalar type and blob size are checked") {
  const std::string path = path_of("double.ckpt");
  pig::Bound<DoubleSet> a, b;
  for (int i = 0; i < 6; ++i) a.set.w.data[i] = 1.0 / (i + 3);
  std::uint32_t counter = 17;
  pig::Checkpoint ca;
  ca.add("x", a).add_value("counter", counter);
  ca.save(path);
  std::uint32_t counter_b = 0;
  pig::Checkpoint cb;
  cb.add("x", b).add_value("counter", counter_b);
  cb.load(path);
  CHECK(std::memcmp(a.set.w.data, b.set.w.data, 6 * sizeof(double)) == 0);
  CHECK(counter_b == 17);

  // Same names and shapes but float: rejected, naming the scalar types.
  pig::Bound<FloatSet> f;
  pig::Checkpoint cf;
  std::uint32_t counter_f = 0;
  cf.add("x", f).add_value("counter", counter_f);
  std::string msg;
  try {
    cf.load(path);
  } catch (const pig::Error& e) {
    msg = e.what();
  }
  CHECK(msg.find("section 'x' stores float64 in the file but float32 here") != std::string::npos);

  // A blob of another size: rejected, naming the blob.
  pig::Bound<DoubleSet> d;
  std::uint64_t wide = 0;
  pig::Checkpoint cd;
  cd.add("x", d).add_value("counter", wide);
  msg.clear();
  try {
    cd.load(path);
  } catch (const pig::Error& e) {
    msg = e.what();
  }
  CHECK(msg.find("blob 'counter' is 4 bytes in the file but 8 here") != std::string::npos);
  CHECK(wide == 0);
}

TEST_CASE("checkpoint: registration errors and unwritable paths") {
  Run<4> r;
  CHECK_THROWS_AS(r.ck.add("params", r.params), pig::Error);  // duplicate name
  std::string msg;
  try {
    r.ck.save(path_of("no_such_dir/x.ckpt"));
  } catch (const pig::Error& e) {
    msg = e.what();
  }
  CHECK(msg.find("cannot create") != std::string::npos);
}

}  // namespace test_checkpoint
