// Counters of the USB ToF driver: written by its I/O thread, read by anyone (logs, the backreach tool).
#pragma once

#include <atomic>
#include <cstdint>

namespace drv::usbtof {

//! A consistent-enough copy for reports (each field is read atomically, not all together).
struct CounterSnapshot {
  uint64_t frames = 0;            //!< valid frames handed to the consumer's slot
  uint64_t drops = 0;             //!< frames lost, each once: dropped here (bad, partial, stale) or missing upstream
  uint64_t crc_errors = 0;        //!< header or payload CRC-32 mismatches (each drops one frame)
  uint64_t bad_headers = 0;       //!< CRC-valid headers outside the protocol's limits (absurd length, resolution...)
  uint64_t partial_frames = 0;    //!< frames cut short by a short packet before their payload was complete
  uint64_t resyncs = 0;           //!< times the assembler skipped non-frame bytes and found the magic again
  uint64_t garbage_bytes = 0;     //!< bytes skipped while hunting for the magic
  uint64_t seq_gaps = 0;          //!< sequence jumps not explained by frames dropped here (lost upstream)
  uint64_t seq_stale = 0;         //!< frames whose sequence did not advance (dropped: never hand out old data)
  uint64_t transfer_errors = 0;   //!< bulk transfers that completed with an error (not counting unplug/cancel)
  uint64_t disconnects = 0;       //!< the device went away while streaming
  uint64_t stalls = 0;            //!< no frame for the stall timeout while streaming: reset, then reopen
  uint64_t open_failures = 0;     //!< failed connect attempts (not found, claim, info, configure)
  uint64_t reconnects = 0;        //!< successful connects after the first one
  uint64_t cancel_timeouts = 0;   //!< stops whose transfer cancel did not complete within its bound
  uint64_t hotplug_arrivals = 0;  //!< libusb hotplug arrivals of the device seen while backing off
  uint64_t found_by_hotplug = 0;  //!< reconnects whose attempt a hotplug arrival started
  uint64_t found_by_backoff = 0;  //!< reconnects whose attempt the backoff timer started (a stall's reopen: neither)
};

class Counters {
 public:
  std::atomic<uint64_t> frames{0}, drops{0}, crc_errors{0}, bad_headers{0}, partial_frames{0}, resyncs{0},
      garbage_bytes{0}, seq_gaps{0}, seq_stale{0}, transfer_errors{0}, disconnects{0}, stalls{0}, open_failures{0},
      reconnects{0}, cancel_timeouts{0}, hotplug_arrivals{0}, found_by_hotplug{0}, found_by_backoff{0};

  static void inc(std::atomic<uint64_t>& c, uint64_t n = 1) { c.fetch_add(n, std::memory_order_relaxed); }

  CounterSnapshot snapshot() const {
    CounterSnapshot s;
    s.frames = frames.load(std::memory_order_relaxed);
    s.drops = drops.load(std::memory_order_relaxed);
    s.crc_errors = crc_errors.load(std::memory_order_relaxed);
    s.bad_headers = bad_headers.load(std::memory_order_relaxed);
    s.partial_frames = partial_frames.load(std::memory_order_relaxed);
    s.resyncs = resyncs.load(std::memory_order_relaxed);
    s.garbage_bytes = garbage_bytes.load(std::memory_order_relaxed);
    s.seq_gaps = seq_gaps.load(std::memory_order_relaxed);
    s.seq_stale = seq_stale.load(std::memory_order_relaxed);
    s.transfer_errors = transfer_errors.load(std::memory_order_relaxed);
    s.disconnects = disconnects.load(std::memory_order_relaxed);
    s.stalls = stalls.load(std::memory_order_relaxed);
    s.open_failures = open_failures.load(std::memory_order_relaxed);
    s.reconnects = reconnects.load(std::memory_order_relaxed);
    s.cancel_timeouts = cancel_timeouts.load(std::memory_order_relaxed);
    s.hotplug_arrivals = hotplug_arrivals.load(std::memory_order_relaxed);
    s.found_by_hotplug = found_by_hotplug.load(std::memory_order_relaxed);
    s.found_by_backoff = found_by_backoff.load(std::memory_order_relaxed);
    return s;
  }
};

}  // namespace drv::usbtof
