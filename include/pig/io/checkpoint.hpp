// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// Checkpoint: parameters, optimizer state and any named extra blobs (RNG
/// state, step counters, Lagrange multipliers) in one binary file.
///
/// A Checkpoint object is a list of named sections that point at live objects;
/// the same list is used to save and to load, so the two can never disagree on
/// the layout:
///
///     pig::Checkpoint ck;
///     ck.add("wm", wm_params).add("wm_opt", wm_adam).add("rng", rng).add_value("step", step);
///     ck.save(path);   // writes path.tmp, then renames it over path (atomic on POSIX)
///     ck.load(path);   // validates the whole file first, then overwrites the objects
///
/// File format, version 1 (all integers little-endian):
///
///     offset  size  field
///     0       8     magic "PIGCKPT\0"
///     8       4     u32 format version (1)
///     12      4     u32 reserved (0)
///     16      8     u64 total file size in bytes
///     24      8     u64 shape hash: FNV-1a 64 of the description bytes below
///     32      8     u64 description size D
///     40      D     description: per section
///                     u32 kind (1 tensors, 2 bytes), u32 name length, name,
///                     tensors: u32 scalar code (1 float32, 2 float64), u32 count,
///                              per tensor u32 name length, name, u32 rows, u32 cols
///                     bytes:   u64 size
///     40+D    ...   payload: per section in order, the tensors' values packed
///                   (column-major, no padding) or the raw bytes
///     end-8   8     u64 checksum: FNV-1a 64 of every byte before it
///
/// load() checks, in this order and each with its own message naming the path:
/// the file opens (missing file), the magic, the format version, the length
/// (truncated / trailing bytes), the checksum (corruption), and the description
/// against this Checkpoint's sections (shape mismatch, naming the first tensor or
/// blob that differs). Only when all pass is any destination written, so on any
/// pig::Error every registered object is untouched.

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <type_traits>
#include <unistd.h>
#include <utility>
#include <vector>

#include "pig/core/error.hpp"
#include "pig/core/rng.hpp"
#include "pig/core/tensor_set.hpp"
#include "pig/optim/adam.hpp"
#include "pig/optim/ema.hpp"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "pig checkpoints are written in host byte order and need a little-endian host."
#endif

namespace pig {

namespace detail {

/// FNV-1a 64 (Fowler-Noll-Vo): simple, byte-at-a-time, good at catching flips.
struct Fnv1a64 {
  std::uint64_t h = 0xcbf29ce484222325ull;
  void update(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= p[i];
      h *= 0x100000001b3ull;
    }
  }
};

inline void put_u32(std::vector<unsigned char>& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
inline void put_u64(std::vector<unsigned char>& b, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i)));
}
inline void put_str(std::vector<unsigned char>& b, const std::string& s) {
  put_u32(b, static_cast<std::uint32_t>(s.size()));
  b.insert(b.end(), s.begin(), s.end());
}
inline std::uint32_t get_u32(const unsigned char* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
inline std::uint64_t get_u64(const unsigned char* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

/// Bounds-checked reader over the description bytes.
struct DescReader {
  const unsigned char* p;
  std::size_t n;
  std::size_t pos = 0;
  bool ok = true;
  /// True (and advances) when `k` more bytes are available; otherwise marks the read failed.
  bool take(std::size_t k) {
    if (!ok || n - pos < k) {
      ok = false;
      return false;
    }
    pos += k;
    return true;
  }
  std::uint32_t u32() { return take(4) ? get_u32(p + pos - 4) : 0u; }
  std::uint64_t u64() { return take(8) ? get_u64(p + pos - 8) : 0u; }
  std::string str() {
    const std::uint32_t len = u32();
    if (!take(len)) return {};
    return std::string(reinterpret_cast<const char*>(p + pos - len), len);
  }
};

}  // namespace detail

/// A named list of objects saved to and loaded from one checkpoint file.
/// It stores pointers: every registered object must outlive the Checkpoint and
/// stay at its address (hold them in the same long-lived struct, as a trainer does).
class Checkpoint {
 public:
  /// First 8 bytes of every checkpoint file.
  static constexpr char kMagic[8] = {'P', 'I', 'G', 'C', 'K', 'P', 'T', '\0'};
  /// The format version this build writes and reads.
  static constexpr std::uint32_t kVersion = 1;
  /// Size of the fixed header before the layout description.
  static constexpr std::size_t kHeaderBytes = 40;

  /// Registers every tensor of a buffer (float or double) under `name`.
  template <class S>
  Checkpoint& add(const std::string& name, TensorBuffer<S>& buffer) {
    static_assert(std::is_same_v<S, float> || std::is_same_v<S, double>, "Checkpoints store float or double tensors.");
    Section s;
    s.name = checked_name(name);
    s.kind = kTensors;
    s.scalar_code = std::is_same_v<S, float> ? 1u : 2u;
    s.scalar_bytes = sizeof(S);
    s.infos = &buffer.tensors();
    s.base = reinterpret_cast<unsigned char*>(buffer.data());
    sections_.push_back(std::move(s));
    return *this;
  }

  /// Registers a bound tensor set (parameters, a slow copy, ...).
  template <class Set, class S>
  Checkpoint& add(const std::string& name, Bound<Set, S>& bound) {
    return add(name, bound.buffer);
  }

  /// Registers an optimizer group: `name.m`, `name.v` and the step count `name.steps`.
  template <class Set, class S>
  Checkpoint& add(const std::string& name, AdamGroup<Set, S>& opt) {
    add(name + ".m", opt.m().buffer);
    add(name + ".v", opt.v().buffer);
    return add_value(name + ".steps", opt.steps());
  }

  /// Registers an EMA copy: `name.slow` and its update count `name.updates`.
  template <class Set, class S>
  Checkpoint& add(const std::string& name, Ema<Set, S>& ema) {
    add(name + ".slow", ema.slow().buffer);
    return add_value(name + ".updates", ema.updates());
  }

  /// Registers a generator's full state, so a resumed run continues the same stream.
  Checkpoint& add(const std::string& name, Rng& rng) {
    return add_blob(
        name, sizeof(Rng::State),
        [&rng](unsigned char* dst) {
          const Rng::State st = rng.state();
          std::memcpy(dst, &st, sizeof st);
        },
        [&rng](const unsigned char* src) {
          Rng::State st;
          std::memcpy(&st, src, sizeof st);
          rng.set_state(st);
        });
  }

  /// Registers a trivially copyable value (a counter, a struct of scalars).
  template <class T>
  Checkpoint& add_value(const std::string& name, T& value) {
    static_assert(std::is_trivially_copyable_v<T>, "add_value stores raw bytes, so T must be trivially copyable.");
    return add_bytes(name, &value, sizeof(T));
  }

  /// Registers `size` raw bytes at `data`.
  Checkpoint& add_bytes(const std::string& name, void* data, std::size_t size) {
    auto* p = static_cast<unsigned char*>(data);
    return add_blob(
        name, size, [p, size](unsigned char* dst) { std::memcpy(dst, p, size); },
        [p, size](const unsigned char* src) { std::memcpy(p, src, size); });
  }

  /// FNV-1a 64 of the layout description (section kinds and names, tensor names
  /// and shapes, scalar types, blob sizes). Equal hashes mean compatible files.
  std::uint64_t shape_hash() const {
    const std::vector<unsigned char> d = description();
    detail::Fnv1a64 h;
    h.update(d.data(), d.size());
    return h.h;
  }

  /// Writes every section to `path` (via `path.tmp` and an atomic rename).
  /// Throws pig::Error if the file cannot be written; `path` is then unchanged.
  void save(const std::string& path) const {
    const std::vector<unsigned char> desc = description();
    detail::Fnv1a64 shape;
    shape.update(desc.data(), desc.size());
    const std::uint64_t total = kHeaderBytes + desc.size() + payload_bytes() + 8;

    std::vector<unsigned char> head;
    head.insert(head.end(), kMagic, kMagic + 8);
    detail::put_u32(head, kVersion);
    detail::put_u32(head, 0);
    detail::put_u64(head, total);
    detail::put_u64(head, shape.h);
    detail::put_u64(head, desc.size());

    const std::string tmp = path + ".tmp";
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    PIG_CHECK(f != nullptr, "checkpoint '", path, "': cannot create '", tmp, "': ", std::strerror(errno));
    detail::Fnv1a64 sum;
    bool ok = true;
    auto put = [&](const void* data, std::size_t n) {
      if (!ok || n == 0) return;
      sum.update(data, n);
      ok = std::fwrite(data, 1, n, f) == n;
    };
    put(head.data(), head.size());
    put(desc.data(), desc.size());
    std::vector<unsigned char> blob;
    for (const Section& s : sections_) {
      if (s.kind == kTensors) {
        for (const TensorInfo& t : *s.infos)
          put(s.base + t.offset * s.scalar_bytes, static_cast<std::size_t>(t.rows) * t.cols * s.scalar_bytes);
      } else {
        blob.assign(s.size, 0);
        s.read(blob.data());
        put(blob.data(), blob.size());
      }
    }
    unsigned char tail[8];
    for (int i = 0; i < 8; ++i) tail[i] = static_cast<unsigned char>(sum.h >> (8 * i));
    if (ok) ok = std::fwrite(tail, 1, 8, f) == 8;
    // fsync before the rename, so a crash leaves either the old or the new file.
    if (ok) ok = std::fflush(f) == 0 && ::fsync(::fileno(f)) == 0;
    const int err = errno;
    const bool closed = std::fclose(f) == 0;
    if (!ok || !closed) {
      std::remove(tmp.c_str());
      detail::raise("checkpoint '", path, "': writing '", tmp, "' failed: ", std::strerror(err));
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
      const int e = errno;
      std::remove(tmp.c_str());
      detail::raise("checkpoint '", path, "': renaming '", tmp, "' into place failed: ", std::strerror(e));
    }
  }

  /// Reads `path`, validates it completely against the registered sections, and
  /// only then overwrites them. Throws pig::Error (destinations untouched) for a
  /// missing file, bad magic, unsupported version, truncated file, trailing
  /// bytes, checksum mismatch, or a layout that differs from this Checkpoint's.
  void load(const std::string& path) {
    const std::vector<unsigned char> file = read_file(path);
    const std::size_t n = file.size();
    const unsigned char* p = file.data();
    const std::string where = "checkpoint '" + path + "': ";
    PIG_CHECK(n >= sizeof kMagic, where, "file is truncated (", n, " bytes, shorter than the magic number)");
    PIG_CHECK(std::memcmp(p, kMagic, sizeof kMagic) == 0, where, "not a pig checkpoint (bad magic number)");
    PIG_CHECK(n >= kHeaderBytes, where, "file is truncated (", n, " bytes, shorter than the ", kHeaderBytes,
              "-byte header)");
    const std::uint32_t version = detail::get_u32(p + 8);
    PIG_CHECK(version == kVersion, where, "unsupported format version ", version, " (this build reads version ",
              kVersion, ")");
    const std::uint64_t declared = detail::get_u64(p + 16);
    PIG_CHECK(n >= declared, where, "file is truncated (", n, " bytes, the header says ", declared, ")");
    PIG_CHECK(n == declared, where, "file has ", n - declared, " trailing bytes after the declared ", declared);
    PIG_CHECK(declared >= kHeaderBytes + 8, where, "malformed header (declared size ", declared, ")");
    detail::Fnv1a64 sum;
    sum.update(p, n - 8);
    const std::uint64_t stored = detail::get_u64(p + n - 8);
    PIG_CHECK(sum.h == stored, where, "checksum mismatch, the file is corrupt (stored ", std::hex, stored,
              ", computed ", sum.h, ")");

    // The bytes are as written; now compare the layout with ours.
    const std::uint64_t desc_size = detail::get_u64(p + 32);
    PIG_CHECK(desc_size <= n - kHeaderBytes - 8, where, "malformed header (description size ", desc_size, ")");
    const std::vector<unsigned char> mine = description();
    const std::uint64_t file_hash = detail::get_u64(p + 24);
    if (file_hash != shape_hash() || desc_size != mine.size() ||
        std::memcmp(p + kHeaderBytes, mine.data(), mine.size()) != 0)
      detail::raise(where, "shape mismatch: ",
                    first_difference(p + kHeaderBytes, static_cast<std::size_t>(desc_size)),
                    " (shape hash in file ", std::hex, file_hash, ", expected ", shape_hash(), ")");
    PIG_CHECK(kHeaderBytes + desc_size + payload_bytes() + 8 == n, where, "payload size does not match the layout");

    // Everything checked: copy into the destinations.
    const unsigned char* q = p + kHeaderBytes + desc_size;
    for (Section& s : sections_) {
      if (s.kind == kTensors) {
        for (const TensorInfo& t : *s.infos) {
          const std::size_t bytes = static_cast<std::size_t>(t.rows) * t.cols * s.scalar_bytes;
          std::memcpy(s.base + t.offset * s.scalar_bytes, q, bytes);
          q += bytes;
        }
      } else {
        s.write(q);
        q += s.size;
      }
    }
  }

 private:
  enum Kind : std::uint32_t { kTensors = 1, kBytes = 2 };

  struct Section {
    std::string name;
    Kind kind = kTensors;
    // tensors
    std::uint32_t scalar_code = 0;
    std::uint32_t scalar_bytes = 0;
    const std::vector<TensorInfo>* infos = nullptr;
    unsigned char* base = nullptr;
    // bytes
    std::size_t size = 0;
    std::function<void(unsigned char*)> read;
    std::function<void(const unsigned char*)> write;
  };

  std::string checked_name(const std::string& name) const {
    PIG_CHECK(!name.empty(), "Checkpoint: section names must not be empty");
    for (const Section& s : sections_) PIG_CHECK(s.name != name, "Checkpoint: section '", name, "' added twice");
    return name;
  }

  Checkpoint& add_blob(const std::string& name, std::size_t size, std::function<void(unsigned char*)> read,
                       std::function<void(const unsigned char*)> write) {
    Section s;
    s.name = checked_name(name);
    s.kind = kBytes;
    s.size = size;
    s.read = std::move(read);
    s.write = std::move(write);
    sections_.push_back(std::move(s));
    return *this;
  }

  std::vector<unsigned char> description() const {
    std::vector<unsigned char> d;
    for (const Section& s : sections_) {
      detail::put_u32(d, s.kind);
      detail::put_str(d, s.name);
      if (s.kind == kTensors) {
        detail::put_u32(d, s.scalar_code);
        detail::put_u32(d, static_cast<std::uint32_t>(s.infos->size()));
        for (const TensorInfo& t : *s.infos) {
          detail::put_str(d, t.name);
          detail::put_u32(d, static_cast<std::uint32_t>(t.rows));
          detail::put_u32(d, static_cast<std::uint32_t>(t.cols));
        }
      } else {
        detail::put_u64(d, s.size);
      }
    }
    return d;
  }

  std::uint64_t payload_bytes() const {
    std::uint64_t n = 0;
    for (const Section& s : sections_) {
      if (s.kind == kTensors)
        for (const TensorInfo& t : *s.infos) n += static_cast<std::uint64_t>(t.rows) * t.cols * s.scalar_bytes;
      else
        n += s.size;
    }
    return n;
  }

  static const char* scalar_name(std::uint32_t code) { return code == 1 ? "float32" : code == 2 ? "float64" : "?"; }

  /// Walks the file's description next to ours and names the first difference.
  std::string first_difference(const unsigned char* desc, std::size_t size) const {
    detail::DescReader r{desc, size};
    auto shape = [](std::uint32_t rows, std::uint32_t cols) { return std::to_string(rows) + "x" + std::to_string(cols); };
    for (const Section& s : sections_) {
      if (r.pos == size) return "section '" + s.name + "' is missing from the file";
      const std::uint32_t kind = r.u32();
      const std::string name = r.str();
      if (!r.ok) return "the file's layout description is malformed";
      if (name != s.name) return "the file has section '" + name + "' where '" + s.name + "' is expected";
      if (kind != s.kind) return "section '" + s.name + "' has a different kind in the file";
      if (s.kind == kBytes) {
        const std::uint64_t bytes = r.u64();
        if (r.ok && bytes != s.size)
          return "blob '" + s.name + "' is " + std::to_string(bytes) + " bytes in the file but " +
                 std::to_string(s.size) + " here";
        continue;
      }
      const std::uint32_t code = r.u32();
      const std::uint32_t count = r.u32();
      if (!r.ok) return "the file's layout description is malformed";
      if (code != s.scalar_code)
        return "section '" + s.name + "' stores " + scalar_name(code) + " in the file but " +
               scalar_name(s.scalar_code) + " here";
      for (std::size_t i = 0; i < s.infos->size(); ++i) {
        const TensorInfo& t = (*s.infos)[i];
        const std::string full = s.name + "/" + t.name;
        if (i >= count) return "tensor '" + full + "' is missing from the file";
        const std::string tname = r.str();
        const std::uint32_t rows = r.u32();
        const std::uint32_t cols = r.u32();
        if (!r.ok) return "the file's layout description is malformed";
        if (tname != t.name)
          return "the file has tensor '" + s.name + "/" + tname + "' where '" + full + "' is expected";
        if (rows != static_cast<std::uint32_t>(t.rows) || cols != static_cast<std::uint32_t>(t.cols))
          return "tensor '" + full + "' is " + shape(rows, cols) + " in the file but " +
                 shape(static_cast<std::uint32_t>(t.rows), static_cast<std::uint32_t>(t.cols)) + " here";
      }
      if (count > s.infos->size())
        return "section '" + s.name + "' has " + std::to_string(count) + " tensors in the file but " +
               std::to_string(s.infos->size()) + " here";
    }
    if (r.pos != size) return "the file has more sections than expected";
    return "layout descriptions differ";
  }

  static std::vector<unsigned char> read_file(const std::string& path) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (f == nullptr) {
      const int e = errno;
      if (e == ENOENT) detail::raise("checkpoint '", path, "': file not found");
      detail::raise("checkpoint '", path, "': cannot open for reading: ", std::strerror(e));
    }
    std::vector<unsigned char> data;
    unsigned char buf[1 << 16];
    std::size_t got;
    while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) data.insert(data.end(), buf, buf + got);
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    PIG_CHECK(!failed, "checkpoint '", path, "': read error: ", std::strerror(errno));
    return data;
  }

  std::vector<Section> sections_;
};

}  // namespace pig
