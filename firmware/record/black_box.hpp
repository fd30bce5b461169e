// BlackBox: the last N seconds of frames (and face observations) kept in preallocated memory, written
// out as a recording when something goes wrong (a deadline miss, tracking lost), so that a maintainer can
// replay exactly the frames around it.
//
// Feeding is the recorder's: push() copies the frame into a lock-free SPSC ring slot and returns (a full
// ring drops and counts). The black box's own thread compresses each frame into a fixed byte ring (the
// history; the oldest entries are evicted by age and by space) and keeps the stream's first
// `prefix_frames` frames apart (those the pipeline learned its background from), so that a replay of a
// dump learns the same background. trigger() is lock-free and wait-free from any thread (the RT thread
// calls it); the thread then collects `post_frames` more frames and writes
//   DIR/blackbox-NNN.brec: INFO, CONF, MARK (reason, trigger frame), the prefix frames, the history, ENDS.
// A trigger while one is being collected or written is coalesced into it (counted); after max_dumps
// dumps further triggers are refused (counted).
//
// Memory: history_bytes + prefix_bytes + zlib's state at construction; slots frames of the camera's
// mode (20 bytes a pixel) and one payload and one shuffle buffer of that mode at start(). After
// start(), push(), pushEyes() and trigger() make no heap allocation, take no lock and never wait.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "firmware/base/error_text.hpp"
#include "firmware/base/slot_ring.hpp"
#include "firmware/base/status.hpp"
#include "firmware/config/capacities.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/record/codec.hpp"
#include "firmware/record/frame_slot.hpp"
#include "firmware/record/writer.hpp"
#include "hal/tof_camera.hpp"
#include "rt_pipeline/scene.hpp"
#include "rt_pipeline/types.hpp"

namespace fw::rec {

struct BlackBoxConfig {
  uint32_t slots = 8;
  uint32_t eye_slots = 64;
  float seconds = 4.0f;       //!< history kept before the trigger frame (sensor time)
  uint32_t post_frames = 22;  //!< frames after the trigger frame included (about 1 s)
  uint64_t history_bytes = 48ull << 20;
  uint32_t prefix_frames = cfg::kDefaultBackgroundFrames;
  uint64_t prefix_bytes = 32ull << 20;
  uint32_t max_dumps = 16;
  Codec codec = kDefaultCodec;  //!< kCodecZstd or kCodecDeflate
  int level = 1;                //!< the codec's level; 0: store frames raw
};

struct BlackBoxCounters {
  uint64_t frames_pushed = 0;
  uint64_t frames_dropped = 0;  //!< ring full
  uint64_t frames_invalid = 0;
  uint64_t frames_evicted_space = 0;  //!< left the history for lack of memory before their time was up
  uint32_t history_frames = 0;        //!< frames in memory now
  uint32_t prefix_frames = 0;
  uint32_t prefix_overflow = 0;  //!< prefix frames that did not fit prefix_bytes
  uint32_t triggers = 0;         //!< accepted
  uint32_t coalesced = 0;        //!< arrived while one was being collected or written
  uint32_t refused = 0;          //!< after max_dumps
  uint32_t dumps = 0;            //!< files written
  uint32_t dump_failures = 0;
};

class BlackBox {
 public:
  explicit BlackBox(const BlackBoxConfig& c);
  ~BlackBox();
  BlackBox(const BlackBox&) = delete;
  BlackBox& operator=(const BlackBox&) = delete;

  //! Reserves the ring's frames for `info`'s mode and starts the thread; dumps go to directory `dir`
  //! (must exist). InvalidArg for a bad config or mode, NoSpace when memory ran out.
  Status start(const char* dir, const hal::TofDeviceInfo& info, const rt::PipelineParams& params, fw::ErrorText* err);
  //! I/O side, one thread. Ok, NoSpace (ring full, counted), NotReady (not running), InvalidArg (counted).
  Status push(const hal::TofFrameView& f, int64_t t_receive_ns);
  //! Face tracker side, one thread.
  Status pushEyes(const rt::EyePositions& e);
  //! Any thread, wait-free: asks for a dump around frame `seq` captured at `t_capture_ns`. False when
  //! coalesced into one in progress, refused (max_dumps) or not running.
  bool trigger(MarkReason why, uint32_t seq, int64_t t_capture_ns);
  //! Writes a pending dump (with the post-trigger frames it has), then stops the thread.
  Status stop(fw::ErrorText* err);

  BlackBoxCounters counters() const;
  //! Path of the newest dump (empty before the first).
  void lastDump(char* out, uint32_t cap) const;
  //! Frames waiting in the ring (a snapshot).
  uint32_t queued() const { return frames_.size(); }
  //! True while a trigger is being collected or written.
  bool busy() const { return trig_state_.load(std::memory_order_acquire) != kIdle; }

 private:
  struct Entry {
    uint64_t off = 0;
    uint32_t len = 0;
    uint32_t type = 0;
    int64_t t_ns = 0;
    uint64_t ordinal = 0;  // frames: position in the stream
  };
  static constexpr uint32_t kMaxEntries = cfg::kMaxBlackBoxEntries;
  enum : uint32_t { kIdle = 0, kClaiming = 1, kReady = 2, kCollecting = 3 };

  void run();
  void activatePending();
  void ingest(FrameSlot& s);
  void ingestEyes();
  bool store(const uint8_t* p, uint32_t n, uint32_t type, int64_t t_ns, uint64_t ordinal);
  void evictOld(int64_t keep_from_ns);
  void popOldest();
  void dump();
  void wake();

  BlackBoxConfig cfg_;
  SlotRing<FrameSlot> frames_;
  SlotRing<rt::EyePositions> eyes_;
  FrameEncoder enc_;
  RecordingWriter w_;
  std::unique_ptr<uint8_t[]> buf_;
  uint32_t buf_bytes_ = 0;
  std::unique_ptr<uint8_t[]> hist_;
  std::unique_ptr<Entry[]> entries_;
  std::unique_ptr<uint8_t[]> prefix_;
  std::unique_ptr<Entry[]> prefix_entries_;
  std::thread thread_;
  char dir_[160] = {};
  hal::TofDeviceInfo info_{};
  rt::PipelineParams params_{};
  fw::ErrorText error_{};

  // History byte ring and its entry ring (black-box thread only).
  uint32_t e_head_ = 0, e_count_ = 0;
  uint64_t h_pos_ = 0;  // where the next entry goes
  uint64_t prefix_used_ = 0;
  uint32_t prefix_count_ = 0;
  uint64_t ordinal_ = 0;
  int64_t newest_t_ = 0;
  Mark active_{};
  uint32_t post_seen_ = 0;

  std::atomic<bool> accepting_{false};
  std::atomic<bool> stop_{false};
  std::atomic<uint32_t> wake_{0};
  std::atomic<uint32_t> trig_state_{kIdle};
  Mark pending_{};  // written by the claiming thread between kClaiming and kReady
  std::atomic<uint64_t> pushed_{0}, dropped_{0}, invalid_{0}, evicted_{0};
  std::atomic<uint32_t> hist_frames_{0}, prefix_frames_{0}, prefix_overflow_{0}, triggers_{0}, coalesced_{0},
      refused_{0}, dumps_{0}, dump_failures_{0};
};

}  // namespace fw::rec
