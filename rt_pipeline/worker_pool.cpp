#include "rt_pipeline/worker_pool.hpp"

#include <chrono>

namespace rt {

int64_t WorkerPool::nowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

uint32_t WorkerPool::defaultWorkers(uint32_t cores, uint32_t reserved_cores) {
  const uint32_t n = cores > reserved_cores ? cores - reserved_cores : 1;
  return n > kMaxWorkers ? kMaxWorkers : n;
}

void WorkerPool::rangeOf(uint32_t w, uint32_t workers, uint32_t n, uint32_t align, uint32_t* begin, uint32_t* end) {
  if (align == 0) align = 1;
  const uint64_t units = (uint64_t{n} + align - 1) / align;
  const uint64_t b = units * w / workers * align, e = units * (w + 1) / workers * align;
  *begin = static_cast<uint32_t>(b < n ? b : n);
  *end = static_cast<uint32_t>(e < n ? e : n);
}

fw::Status WorkerPool::start(uint32_t workers) {
  if (workers < 1 || workers > kMaxWorkers) return fw::Status::InvalidArg;
  if (workers_ > 1 || threads_[1].joinable()) return fw::Status::Busy;
  {
    std::lock_guard<std::mutex> lk(mu_);
    quit_ = false;
    gen_ = 0;
    pending_ = 0;
  }
  for (auto& s : slots_) {
    s.jobs = 0;
    s.last_done_ns = 0;
    s.busy_since_ns = 0;
    s.seen_gen = 0;
  }
  faulted_ = false;
  workers_ = workers;
  for (uint32_t w = 1; w < workers; ++w) threads_[w] = std::thread([this, w] { workerMain(w); });
  return fw::Status::Ok;
}

void WorkerPool::stop() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    quit_ = true;
  }
  go_cv_.notify_all();
  for (uint32_t w = 1; w < kMaxWorkers; ++w)
    if (threads_[w].joinable()) threads_[w].join();
  workers_ = 1;
}

void WorkerPool::injectStall(uint32_t w, int64_t ns, uint32_t times) {
  if (w < 1 || w >= kMaxWorkers) return;
  slots_[w].stall_ns = ns;
  slots_[w].stall_times = times;
}

bool WorkerPool::faulted() const { return faulted_.load(std::memory_order_acquire); }

WorkerPool::Heartbeat WorkerPool::heartbeat(uint32_t w) const {
  if (w >= kMaxWorkers) return {};
  const Slot& s = slots_[w];
  return {s.jobs.load(std::memory_order_relaxed), s.last_done_ns.load(std::memory_order_relaxed),
          s.busy_since_ns.load(std::memory_order_relaxed)};
}

void WorkerPool::workerMain(uint32_t w) {
  Slot& s = slots_[w];
  std::unique_lock<std::mutex> lk(mu_);
  for (;;) {
    go_cv_.wait(lk, [&] { return quit_ || gen_ != s.seen_gen; });
    if (quit_) return;
    s.seen_gen = gen_;
    const Job job = job_;
    void* ctx = ctx_;
    uint32_t b = 0, e = 0;
    rangeOf(w, workers_, n_, align_, &b, &e);
    lk.unlock();
    s.busy_since_ns.store(nowNs(), std::memory_order_relaxed);
    if (s.stall_times.load(std::memory_order_relaxed) > 0) {
      s.stall_times.fetch_sub(1, std::memory_order_relaxed);
      std::this_thread::sleep_for(std::chrono::nanoseconds(s.stall_ns.load(std::memory_order_relaxed)));
    }
    if (b < e) job(ctx, b, e);
    const int64_t t = nowNs();
    s.last_done_ns.store(t, std::memory_order_relaxed);
    s.jobs.fetch_add(1, std::memory_order_relaxed);
    s.busy_since_ns.store(0, std::memory_order_relaxed);
    lk.lock();
    if (s.seen_gen == gen_ && pending_ > 0) --pending_;
    if (pending_ == 0 && faulted_.load(std::memory_order_relaxed)) {
      // The stalled range is done: the pool may be used again once every worker is idle.
      bool idle = true;
      for (uint32_t v = 1; v < workers_; ++v) idle = idle && slots_[v].seen_gen == gen_ && slots_[v].busy_since_ns == 0;
      if (idle) faulted_.store(false, std::memory_order_release);
    }
    done_cv_.notify_all();
  }
}

fw::Status WorkerPool::runCopy(Job job, const void* ctx_in, size_t ctx_bytes, uint32_t n, uint32_t align,
                               int64_t timeout_ns) {
  Slot& me = slots_[0];
  if (workers_ <= 1) {
    me.busy_since_ns.store(nowNs(), std::memory_order_relaxed);
    if (n > 0) job(const_cast<void*>(ctx_in), 0, n);
    me.last_done_ns.store(nowNs(), std::memory_order_relaxed);
    me.jobs.fetch_add(1, std::memory_order_relaxed);
    me.busy_since_ns.store(0, std::memory_order_relaxed);
    return fw::Status::Ok;
  }
  std::unique_lock<std::mutex> lk(mu_);
  if (faulted_.load(std::memory_order_relaxed)) {
    ++timeouts_;
    return fw::Status::Timeout;  // a stalled worker still owns memory of an earlier run
  }
  // No worker is on a range now (not faulted: every range of the last run is done), so the copy of the
  // last context may be overwritten.
  std::memcpy(ctx_buf_, ctx_in, ctx_bytes);
  void* const ctx = ctx_buf_;
  job_ = job;
  ctx_ = ctx;
  n_ = n;
  align_ = align;
  ++gen_;
  pending_ = workers_ - 1;
  lk.unlock();
  go_cv_.notify_all();
  uint32_t b = 0, e = 0;
  rangeOf(0, workers_, n, align, &b, &e);
  me.busy_since_ns.store(nowNs(), std::memory_order_relaxed);
  if (b < e) job(ctx, b, e);
  me.last_done_ns.store(nowNs(), std::memory_order_relaxed);
  me.jobs.fetch_add(1, std::memory_order_relaxed);
  me.busy_since_ns.store(0, std::memory_order_relaxed);
  lk.lock();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::nanoseconds(timeout_ns);
  if (!done_cv_.wait_until(lk, deadline, [&] { return pending_ == 0; })) {
    faulted_.store(true, std::memory_order_release);
    ++timeouts_;
    return fw::Status::Timeout;
  }
  return fw::Status::Ok;
}

}  // namespace rt
