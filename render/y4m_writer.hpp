// A YUV4MPEG2 (.y4m) video writer for headless runs: 8-bit BT.601 limited-range Y'CbCr, 4:4:4 ("C444") or
// 4:2:0 ("C420jpeg": chroma sited in the centre of each 2x2 block, the average of its four pixels). Every
// player and ffmpeg read it; `ffmpeg -i run.y4m run.mp4` makes it shareable.
//
// Memory: the plane buffers are reserved in open(); writeFrame() makes no allocation in this code (stdio's
// own buffer is allocated by the C library on the first write).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <memory>

#include "firmware/base/error_text.hpp"
#include "render/error.hpp"

namespace render {

enum class Chroma : uint8_t { C444, C420 };

class Y4mWriter {
 public:
  Y4mWriter() = default;
  ~Y4mWriter();
  Y4mWriter(const Y4mWriter&) = delete;
  Y4mWriter& operator=(const Y4mWriter&) = delete;

  //! Creates (truncates) `path` and writes the stream header. The frame rate is fps_num / fps_den
  //! (the executive's 1 / 45 ms is 200/9). InvalidArg for a zero or oversized side, an odd side with
  //! C420, or a zero rate; IoError (with strerror) when the file cannot be created or written.
  fw::Status open(const char* path, uint32_t width, uint32_t height, uint32_t fps_num, uint32_t fps_den, Chroma chroma,
                  fw::ErrorText* err);
  //! Appends one frame of 8-bit RGB (rows top to bottom, 3 * width * height bytes).
  fw::Status writeFrame(const uint8_t* rgb, std::size_t bytes, fw::ErrorText* err);
  //! Flushes and closes; IoError when the final flush fails (a full disk shows up here).
  fw::Status close(fw::ErrorText* err);
  uint32_t frames() const { return frames_; }

 private:
  std::FILE* f_ = nullptr;
  uint32_t width_ = 0, height_ = 0, frames_ = 0;
  Chroma chroma_ = Chroma::C444;
  std::unique_ptr<uint8_t[]> y_, cb_, cr_;
  std::size_t chroma_bytes_ = 0;
  char path_[160] = {};
};

//! BT.601 limited range ("studio swing"), 8-bit fixed point: the conversion Y4mWriter applies.
void rgbToYcbcr(uint8_t r, uint8_t g, uint8_t b, uint8_t* y, uint8_t* cb, uint8_t* cr);

}  // namespace render
