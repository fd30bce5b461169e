// A fixed pool of worker threads for the per-point work of a frame (the neighbour search, the outlier
// statistics). Created at start-up, with a count from the configuration (defaultWorkers(): the board's
// cores less those given to I/O and rendering); the threads then never allocate and never go away.
//
// run() splits [0, n) into workers() contiguous ranges, fixed by n, the worker count and an alignment
// alone (rangeOf()); the calling thread does range 0, worker w range w. A job writes only its own range,
// so a stage that reduces the per-point results in index order afterwards gives results bit-identical to
// one thread. The caller waits at most its timeout for the others: a worker that stalls makes run() return
// Timeout (the stage fault), never a hang. Until that worker has finished its stale range and is idle
// again, the pool is faulted and run() refuses at once (Timeout), so no two jobs ever write the same
// memory. Heartbeats (jobs done, the start of the current job) let a supervisor see a stalled worker.
#pragma once

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <mutex>
#include <thread>

#include "firmware/base/status.hpp"

namespace rt {

class WorkerPool {
 public:
  static constexpr uint32_t kMaxWorkers = 8;  //!< the calling thread included
  using Job = void (*)(void* ctx, uint32_t begin, uint32_t end);

  struct Heartbeat {
    uint64_t jobs = 0;          //!< ranges finished since start()
    int64_t last_done_ns = 0;   //!< steady clock at the last finished range (0: none yet)
    int64_t busy_since_ns = 0;  //!< steady clock at the start of the current range; 0 when idle
  };

  WorkerPool() = default;
  ~WorkerPool() { stop(); }
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  //! Start-up only: `workers` in all (1..kMaxWorkers, the caller included; 1 starts no thread).
  //! InvalidArg out of range, Busy when already started, IoError when a thread cannot be created.
  fw::Status start(uint32_t workers);
  //! Stops and joins the threads (waits for a stalled one to finish its range).
  void stop();
  uint32_t workers() const { return workers_; }

  //! Largest job context: the pool keeps its own copy (see run()).
  static constexpr size_t kMaxContextBytes = 64;

  //! Runs `job` over [0, n) in rangeOf() ranges, each call given a pointer to the pool's copy of `ctx`.
  //! Ok when every range is done; Timeout when another worker's range was not done within timeout_ns (or
  //! the pool is still faulted from such a run). The context is copied because a stalled worker outlives
  //! the call that timed out: it must never read the caller's stack frame after run() has returned (what
  //! the context points at must outlive the pool's use: the stage's own buffers). Never allocates. Not
  //! re-entrant: one caller thread.
  template <typename Ctx>
  fw::Status run(Job job, const Ctx& ctx, uint32_t n, uint32_t align, int64_t timeout_ns) {
    static_assert(std::is_trivially_copyable_v<Ctx>, "the pool copies the job's context");
    static_assert(sizeof(Ctx) <= kMaxContextBytes && alignof(Ctx) <= alignof(std::max_align_t), "context too large");
    return runCopy(job, &ctx, sizeof(Ctx), n, align, timeout_ns);
  }
  //! The range of worker w of `workers` over [0, n): contiguous, boundaries multiples of `align` (the last
  //! one ends at n).
  static void rangeOf(uint32_t w, uint32_t workers, uint32_t n, uint32_t align, uint32_t* begin, uint32_t* end);
  //! True after a Timeout until the stalled worker is idle again.
  bool faulted() const;
  //! Worker w's heartbeat (0 is the calling thread's range, whose beats count too).
  Heartbeat heartbeat(uint32_t w) const;
  //! Runs of run() that timed out.
  uint64_t timeouts() const { return timeouts_; }

  //! The default count: the board's cores less those given to I/O and rendering, at least 1, at most
  //! kMaxWorkers.
  static uint32_t defaultWorkers(uint32_t cores, uint32_t reserved_cores);
  //! Fault injection (tests): worker w (>= 1) sleeps `ns` before each of its next `times` ranges.
  void injectStall(uint32_t w, int64_t ns, uint32_t times);

 private:
  struct alignas(64) Slot {
    std::atomic<uint64_t> jobs{0};
    std::atomic<int64_t> last_done_ns{0};
    std::atomic<int64_t> busy_since_ns{0};
    std::atomic<int64_t> stall_ns{0};
    std::atomic<uint32_t> stall_times{0};
    uint64_t seen_gen = 0;  // worker's own
  };
  fw::Status runCopy(Job job, const void* ctx, size_t ctx_bytes, uint32_t n, uint32_t align, int64_t timeout_ns);
  void workerMain(uint32_t w);
  static int64_t nowNs();

  uint32_t workers_ = 1;
  std::array<std::thread, kMaxWorkers> threads_{};
  std::array<Slot, kMaxWorkers> slots_{};
  mutable std::mutex mu_;
  std::condition_variable go_cv_, done_cv_;
  // Guarded by mu_: the posted job.
  Job job_ = nullptr;
  void* ctx_ = nullptr;  // ctx_buf_ once a job is posted
  alignas(std::max_align_t) unsigned char ctx_buf_[kMaxContextBytes] = {};
  uint32_t n_ = 0, align_ = 1;
  uint64_t gen_ = 0;
  uint32_t pending_ = 0;  // ranges of the current generation not yet done by the workers
  bool quit_ = false;
  std::atomic<bool> faulted_{false};
  uint64_t timeouts_ = 0;
};

}  // namespace rt
