// Recorder: continuous recording fed from the I/O side. push() copies a frame into a preallocated slot of
// a lock-free SPSC ring and returns at once (a full ring drops the frame and counts it); the recorder's own
// writer thread compresses and writes it. pushEyes() is the face tracker's own SPSC ring. The file is
// bounded: at the size cap the recorder stops (StopReason::SizeCap, later frames refused and counted) or
// rotates to PATH.1, PATH.2, ... (each a complete recording) up to max_files.
//
// Memory: slots frames of the camera's mode (20 bytes a pixel: 800 KB at 200x200, 6.1 MB at 640x480),
// one payload buffer and one shuffle buffer of that mode, plus zlib's deflate state; the frame buffers
// are reserved by start() from the device info's width and height, the rest at construction.
// After start(), push() and pushEyes() make no heap allocation, take no lock and never wait; the writer
// thread makes none either (one fd, zlib reset per frame); tests/record/test_record_alloc.cpp counts both.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "firmware/base/error_text.hpp"
#include "firmware/base/slot_ring.hpp"
#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/record/codec.hpp"
#include "firmware/record/frame_slot.hpp"
#include "firmware/record/writer.hpp"
#include "hal/tof_camera.hpp"
#include "rt_pipeline/scene.hpp"
#include "rt_pipeline/types.hpp"

namespace fw::rec {

enum class CapPolicy : uint8_t { Stop, Rotate };

struct RecorderConfig {
  uint32_t slots = 8;               //!< frame ring (8: 360 ms of frames at 45 ms)
  uint32_t eye_slots = 64;          //!< face observations ring
  uint64_t max_bytes = 1ull << 30;  //!< cap per file, including its end chunk
  CapPolicy on_cap = CapPolicy::Stop;
  uint32_t max_files = 4;       //!< Rotate: files in the series before the recorder stops
  Codec codec = kDefaultCodec;  //!< kCodecZstd or kCodecDeflate
  int level = 1;                //!< the codec's level; 0: store frames raw
};
//! Smallest max_bytes accepted for frames of `pixels` pixels: the start chunks, one raw frame and the end chunk.
constexpr uint64_t minRecordingBytes(uint32_t pixels) { return 64 * 1024 + uint64_t{payloadBytesFor(pixels)}; }

struct RecorderCounters {
  uint64_t frames_pushed = 0;   //!< accepted by push()
  uint64_t frames_dropped = 0;  //!< ring full
  uint64_t frames_invalid = 0;  //!< views the format cannot hold
  uint64_t frames_written = 0;
  uint64_t frames_refused = 0;  //!< after the cap (or a write error) stopped the recording
  uint64_t eyes_written = 0;
  uint64_t eyes_dropped = 0;
  uint64_t bytes_written = 0;  //!< over all files
  uint64_t raw_bytes = 0;      //!< plane bytes before compression, over the frames written
  uint32_t files = 0;
  uint32_t rotations = 0;
  uint32_t write_errors = 0;
  bool capped = false;  //!< the cap ended the recording
};

class Recorder {
 public:
  explicit Recorder(const RecorderConfig& c);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  //! Reserves the ring's frames for `info`'s mode, creates `path`, writes its start chunks and starts the
  //! writer thread. InvalidArg for a bad config or mode, NoSpace when memory ran out.
  Status start(const char* path, const hal::TofDeviceInfo& info, const rt::PipelineParams& params, fw::ErrorText* err);
  //! I/O side, one thread: Ok (queued), NoSpace (ring full: dropped, counted), NotReady (not recording:
  //! not started, stopped, capped or failed: counted as refused), InvalidArg (unusable view, counted).
  Status push(const hal::TofFrameView& f, int64_t t_receive_ns);
  //! Face tracker side, one thread: Ok, NoSpace (dropped, counted), NotReady.
  Status pushEyes(const rt::EyePositions& e);
  //! Writes what is queued, the end chunk, closes the file and joins the thread. IoError when a write failed.
  //! Call it once the feeding threads have stopped pushing.
  Status stop(fw::ErrorText* err);

  RecorderCounters counters() const;
  bool recording() const { return accepting_.load(std::memory_order_acquire); }
  //! Frames waiting in the ring (a snapshot).
  uint32_t queued() const { return frames_.size(); }

 private:
  void run();
  bool writeFrame(FrameSlot& s);
  bool writeEyes();
  bool openFile(uint32_t index);
  bool finishFile(StopReason why);
  void wake();

  RecorderConfig cfg_;
  SlotRing<FrameSlot> frames_;
  SlotRing<rt::EyePositions> eyes_;
  FrameEncoder enc_;
  RecordingWriter w_;
  std::unique_ptr<uint8_t[]> buf_;
  uint32_t buf_bytes_ = 0;
  std::thread thread_;
  char path_[176] = {};
  hal::TofDeviceInfo info_{};
  rt::PipelineParams params_{};
  fw::ErrorText error_{};

  std::atomic<bool> accepting_{false};
  std::atomic<bool> stop_{false};
  std::atomic<uint32_t> wake_{0};
  // Producer-side counters.
  std::atomic<uint64_t> pushed_{0}, dropped_{0}, invalid_{0}, refused_{0}, eyes_dropped_{0};
  // Writer-side counters.
  std::atomic<uint64_t> written_{0}, eyes_written_{0}, bytes_total_{0}, raw_total_{0};
  std::atomic<uint32_t> files_{0}, rotations_{0}, write_errors_{0};
  std::atomic<bool> capped_{false};
  // Per-file totals (writer thread only).
  EndTotals file_{};
  uint64_t bytes_closed_ = 0;  // bytes of the files already finished
};

}  // namespace fw::rec
