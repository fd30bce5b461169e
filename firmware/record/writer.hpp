// RecordingWriter: a recording file written chunk by chunk through a POSIX file descriptor (no stdio
// buffer, so nothing is allocated after create()). Used by the recorder's and the black box's own threads,
// never by the RT thread. A file cut short by a crash or power loss stays readable up to its last whole chunk.
#pragma once

#include <cstdint>

#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/record/format.hpp"
#include "hal/tof_camera.hpp"
#include "rt_pipeline/types.hpp"

namespace fw::rec {

class RecordingWriter {
 public:
  RecordingWriter() = default;
  ~RecordingWriter() { (void)close(); }
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  //! Creates (or truncates) `path` and writes the file header. IoError with strerror in `err`.
  Status create(const char* path, uint32_t file_flags, fw::ErrorText* err);
  //! Writes the INFO, CONF and BILD chunks every recording starts with.
  Status writeStart(const hal::TofDeviceInfo& info, const rt::PipelineParams& params, fw::ErrorText* err);
  //! Appends one chunk (header with both CRCs, then the payload). IoError on a failed write (disk full).
  Status chunk(uint32_t type, const uint8_t* payload, uint32_t n, fw::ErrorText* err);
  //! Closes the descriptor (idempotent). IoError when close reports a failed delayed write.
  Status close(fw::ErrorText* err = nullptr);

  bool isOpen() const { return fd_ >= 0; }
  uint64_t bytes() const { return bytes_; }
  uint32_t chunks() const { return index_; }
  //! Bytes a chunk with an `n`-byte payload adds to the file.
  static constexpr uint64_t chunkBytes(uint32_t n) { return uint64_t{kChunkHeaderBytes} + n; }

 private:
  Status writeAll(const uint8_t* p, uint32_t n, fw::ErrorText* err);
  int fd_ = -1;
  uint64_t bytes_ = 0;
  uint32_t index_ = 0;
  char path_[192] = {};
};

}  // namespace fw::rec
