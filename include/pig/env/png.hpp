// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// PNG files for the camera and top-down views: write RGB8 through libpng, read
/// any 8/16-bit PNG back as RGB8 (for tests and tools), and tile frames into one
/// contact sheet.
///
/// Writes go to "<path>.tmp" first and are renamed onto <path> only when libpng
/// finished, so a crash or a full disk never leaves a truncated PNG under the
/// real name. Every failure throws pig::Error naming the path.
///
/// libpng reports errors by longjmp. The functions that call setjmp hold only
/// trivially destructible locals (raw pointers, ints), so a longjmp out of
/// libpng skips no C++ destructor.

#include <png.h>

#include <cerrno>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "pig/core/error.hpp"

namespace pig::env {

/// An RGB8 image, row-major, row 0 at the top: rgb.size() == width * height * 3.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;
};

namespace detail {

/// libpng error callback: keep the message, then unwind to the setjmp point.
struct PngErrorState {
  char message[256];
};
inline void png_error_cb(png_structp png, png_const_charp msg) {
  auto* st = static_cast<PngErrorState*>(png_get_error_ptr(png));
  std::snprintf(st->message, sizeof st->message, "%s", msg != nullptr ? msg : "unknown libpng error");
  png_longjmp(png, 1);
}
inline void png_warning_cb(png_structp, png_const_charp) {}

/// Returns nullptr on success, else the error message (in st).
inline const char* png_write_raw(std::FILE* fp, const std::uint8_t* rgb, int width, int height, PngErrorState* st) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, st, png_error_cb, png_warning_cb);
  if (png == nullptr) return "png_create_write_struct failed";
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    return "png_create_info_struct failed";
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return st->message;
  }
  png_init_io(png, fp);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  // Fast settings: these are debug frames, often thousands per run.
  png_set_compression_level(png, 3);
  png_write_info(png, info);
  for (int j = 0; j < height; ++j) {
    png_write_row(png, const_cast<png_bytep>(rgb + static_cast<std::size_t>(j) * static_cast<std::size_t>(width) * 3));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return nullptr;
}

/// Reads into a buffer resized by the caller once the size is known (through
/// `resize`, called outside the setjmp frame's lifetime of C++ objects).
struct PngReadTarget {
  std::uint8_t* (*resize)(void* ctx, int w, int h);
  void* ctx;
};

inline const char* png_read_raw(std::FILE* fp, PngReadTarget target, PngErrorState* st) {
  unsigned char sig[8];
  if (std::fread(sig, 1, 8, fp) != 8 || png_sig_cmp(sig, 0, 8) != 0) return "not a PNG file (bad signature)";
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, st, png_error_cb, png_warning_cb);
  if (png == nullptr) return "png_create_read_struct failed";
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return "png_create_info_struct failed";
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return st->message;
  }
  png_init_io(png, fp);
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  // Normalise every colour type to 8-bit RGB.
  png_set_expand(png);
  png_set_strip_16(png);
  png_set_strip_alpha(png);
  png_set_gray_to_rgb(png);
  const int passes = png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const int w = static_cast<int>(png_get_image_width(png, info));
  const int h = static_cast<int>(png_get_image_height(png, info));
  if (png_get_rowbytes(png, info) != static_cast<std::size_t>(w) * 3) {
    png_destroy_read_struct(&png, &info, nullptr);
    return "unexpected row layout after conversion to RGB8";
  }
  std::uint8_t* data = target.resize(target.ctx, w, h);
  for (int pass = 0; pass < passes; ++pass) {
    for (int j = 0; j < h; ++j) png_read_row(png, data + static_cast<std::size_t>(j) * static_cast<std::size_t>(w) * 3, nullptr);
  }
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return nullptr;
}

}  // namespace detail

/// Writes width x height RGB8 pixels (row-major, row 0 at the top) to `path` as a
/// PNG, through "<path>.tmp" and a rename. Throws pig::Error naming the path.
inline void write_png(const std::string& path, const std::uint8_t* rgb, int width, int height) {
  PIG_CHECK(rgb != nullptr, "write_png: null pixel buffer for ", path);
  PIG_CHECK(width > 0 && height > 0, "write_png: bad size ", width, "x", height, " for ", path);
  const std::string tmp = path + ".tmp";
  std::FILE* fp = std::fopen(tmp.c_str(), "wb");
  PIG_CHECK(fp != nullptr, "write_png: cannot open ", tmp, " for writing: ", std::strerror(errno));
  detail::PngErrorState st{};
  const char* err = detail::png_write_raw(fp, rgb, width, height, &st);
  const bool close_failed = std::fclose(fp) != 0;
  if (err != nullptr || close_failed) {
    const std::string msg = err != nullptr ? std::string(err) : std::string("close failed: ") + std::strerror(errno);
    std::remove(tmp.c_str());
    ::pig::detail::raise("write_png: cannot write ", path, ": ", msg);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string msg = std::strerror(errno);
    std::remove(tmp.c_str());
    ::pig::detail::raise("write_png: cannot rename ", tmp, " to ", path, ": ", msg);
  }
}

inline void write_png(const std::string& path, const Image& img) {
  PIG_CHECK(img.rgb.size() == static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height) * 3,
            "write_png: image buffer size ", img.rgb.size(), " does not match ", img.width, "x", img.height, " for ",
            path);
  write_png(path, img.rgb.data(), img.width, img.height);
}

/// Reads a PNG as RGB8 (palette, grey, 16-bit and alpha are converted; alpha is
/// dropped). Throws pig::Error naming the path if it is missing or corrupt.
inline Image read_png(const std::string& path) {
  std::FILE* fp = std::fopen(path.c_str(), "rb");
  PIG_CHECK(fp != nullptr, "read_png: cannot open ", path, ": ", std::strerror(errno));
  Image img;
  detail::PngReadTarget target{[](void* ctx, int w, int h) -> std::uint8_t* {
                                 auto* im = static_cast<Image*>(ctx);
                                 im->width = w;
                                 im->height = h;
                                 im->rgb.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3, 0);
                                 return im->rgb.data();
                               },
                               &img};
  detail::PngErrorState st{};
  const char* err = detail::png_read_raw(fp, target, &st);
  std::fclose(fp);
  if (err != nullptr) ::pig::detail::raise("read_png: cannot read ", path, ": ", err);
  return img;
}

/// Tiles `count` frames of width x height RGB8 (stored back to back in `frames`)
/// into one image, `columns` per row, separated by `gap` pixels of `gap_rgb`.
inline Image contact_sheet(const std::uint8_t* frames, int count, int width, int height, int columns, int gap = 2,
                           const std::uint8_t gap_rgb[3] = nullptr) {
  PIG_CHECK(frames != nullptr && count > 0, "contact_sheet: no frames");
  PIG_CHECK(width > 0 && height > 0 && columns > 0 && gap >= 0, "contact_sheet: bad layout ", width, "x", height,
            ", columns ", columns, ", gap ", gap);
  const int cols = count < columns ? count : columns;
  const int rows = (count + cols - 1) / cols;
  Image img;
  img.width = cols * width + (cols + 1) * gap;
  img.height = rows * height + (rows + 1) * gap;
  img.rgb.resize(static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height) * 3);
  const std::uint8_t grey[3] = {64, 64, 64};
  const std::uint8_t* g = gap_rgb != nullptr ? gap_rgb : grey;
  for (std::size_t i = 0; i < img.rgb.size(); i += 3) {
    img.rgb[i] = g[0];
    img.rgb[i + 1] = g[1];
    img.rgb[i + 2] = g[2];
  }
  const std::size_t frame_bytes = static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3;
  for (int k = 0; k < count; ++k) {
    const int r = k / cols, c = k % cols;
    const int x0 = gap + c * (width + gap), y0 = gap + r * (height + gap);
    const std::uint8_t* src = frames + static_cast<std::size_t>(k) * frame_bytes;
    for (int j = 0; j < height; ++j) {
      std::memcpy(&img.rgb[(static_cast<std::size_t>(y0 + j) * static_cast<std::size_t>(img.width) +
                            static_cast<std::size_t>(x0)) * 3],
                  src + static_cast<std::size_t>(j) * static_cast<std::size_t>(width) * 3,
                  static_cast<std::size_t>(width) * 3);
    }
  }
  return img;
}

}  // namespace pig::env
