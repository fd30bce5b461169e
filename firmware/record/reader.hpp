// RecordingReader: reads a recording chunk by chunk and checks everything it reads (file header, sync
// words, chunk indices, lengths against the format's limits, both CRC-32s, every payload's fields). The
// first bad or missing byte ends the recording with a clear error naming the byte offset and chunk; what
// came before it is the valid prefix and has already been handed out. Maintainer-side code: open() sizes the
// buffers from the recording's INFO chunk (its camera mode), and next() then allocates nothing.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/record/codec.hpp"
#include "firmware/record/format.hpp"
#include "hal/tof_camera.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/scene.hpp"
#include "rt_pipeline/types.hpp"

namespace fw::rec {

//! One chunk after the start of the file. For a frame, the reader's frame()/meta()/view() hold it.
struct ReadItem {
  uint32_t type = 0;
  uint32_t index = 0;   //!< chunk index in the file
  uint64_t offset = 0;  //!< byte offset of its header
  rt::EyePositions eyes{};
  Mark mark{};
  EndTotals end{};
};

class RecordingReader {
 public:
  RecordingReader();
  ~RecordingReader();
  RecordingReader(const RecordingReader&) = delete;
  RecordingReader& operator=(const RecordingReader&) = delete;

  //! Opens `path` and reads its header, INFO and CONF chunks (and BILD from format 1.1 on). IoError (cannot open/read), BadData
  //! (not a recording, damaged start), Unsupported (another major version).
  Status open(const char* path, fw::ErrorText* err);
  //! The next chunk: Ok with `item`; NotReady after the end chunk (a cleanly closed recording). Any damage
  //! or truncation: BadData with the reason in `err` (and nothing more is read).
  Status next(ReadItem& item, fw::ErrorText* err);

  const hal::TofDeviceInfo& info() const { return info_; }
  const rt::PipelineParams& params() const { return params_; }
  uint32_t configKeysMissing() const { return missing_; }
  //! The writing build's identity; false for files older than format 1.1, which carry none.
  bool hasBuild() const { return has_build_; }
  const BuildStamp& build() const { return build_; }
  //! configHash() of the CONF payload as read (the recorded stamp's config_hash names the one written).
  uint64_t configHashRead() const { return config_hash_; }
  uint32_t fileFlags() const { return flags_; }
  uint16_t versionMinor() const { return minor_; }
  const hal::TofFrame& frame() const { return *frame_; }
  const FrameMeta& meta() const { return meta_; }
  //! The last frame as it was recorded (planes that were absent are null).
  hal::TofFrameView view() const { return viewOf(*frame_, meta_.planes); }
  uint64_t offset() const { return offset_; }
  uint32_t chunksSkipped() const { return skipped_; }  //!< unknown chunk types (a newer minor version)
  bool sawEnd() const { return ended_; }

 private:
  Status fail(fw::ErrorText* err, const char* fmt, ...) __attribute__((format(printf, 3, 4)));
  uint32_t readUpTo(uint8_t* p, uint32_t n);
  Status readChunk(uint32_t& type, uint32_t& n, fw::ErrorText* err);

  std::FILE* f_ = nullptr;
  char path_[192] = {};
  uint64_t offset_ = 0;
  uint32_t index_ = 0;
  uint32_t flags_ = 0;
  uint16_t minor_ = 0;
  uint32_t missing_ = 0;
  uint32_t skipped_ = 0;
  bool ended_ = false;
  bool failed_ = false;
  bool has_build_ = false;
  BuildStamp build_{};
  uint64_t config_hash_ = 0;
  hal::TofDeviceInfo info_{};
  rt::PipelineParams params_{};
  FrameMeta meta_{};
  std::unique_ptr<uint8_t[]> payload_;
  uint32_t payload_cap_ = 0;
  std::unique_ptr<hal::TofFrame> frame_;
  FrameDecoder decoder_;
};

//! A short name for a chunk type ("FRAM"), for messages.
const char* chunkName(uint32_t type, char out[5]);

}  // namespace fw::rec
