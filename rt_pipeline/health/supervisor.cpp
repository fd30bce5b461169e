#include "rt_pipeline/health/supervisor.hpp"

#include <cstdio>
#include <cstring>

namespace rt::health {

static_assert(std::atomic<int64_t>::is_always_lock_free && std::atomic<uint64_t>::is_always_lock_free,
              "heartbeats must be lock-free on every target");
static_assert(kMaxThreads <= 127, "HealthReport::worst is an int8_t");

const char* levelName(Level l) {
  switch (l) {
    case Level::Starting: return "starting";
    case Level::Ok: return "ok";
    case Level::Warning: return "warning";
    case Level::Fatal: return "fatal";
  }
  return "unknown";
}

const char* stateName(State s) {
  switch (s) {
    case State::Starting: return "starting";
    case State::Ok: return "ok";
    case State::Degraded: return "degraded";
    case State::Fault: return "fault";
    case State::Stopped: return "stopped";
  }
  return "unknown";
}

namespace {
uint16_t ledMask(State s) {
  switch (s) {
    case State::Starting: return kLedStarting;
    case State::Ok: return kLedOk;
    case State::Degraded: return kLedDegraded;
    case State::Fault: return kLedFault;
    case State::Stopped: return kLedStopped;
  }
  return kLedStopped;
}
long long msOf(int64_t ns) { return static_cast<long long>(ns / kMs); }
}  // namespace

Supervisor::Supervisor(const SupervisorConfig& config) : config_(config) {}

fw::Result<ThreadId> Supervisor::registerThread(const char* name, int64_t warn_ns, int64_t fatal_ns) {
  if (!setupOpen()) return fw::Status::Busy;
  if (name == nullptr || name[0] == '\0' || warn_ns <= 0 || fatal_ns <= warn_ns) return fw::Status::InvalidArg;
  const uint32_t n = count_.load(std::memory_order_relaxed);
  if (n >= kMaxThreads) return fw::Status::NoSpace;
  Entry& e = entries_[n];
  std::snprintf(e.name, sizeof e.name, "%s", name);
  e.warn_ns = warn_ns;
  e.fatal_ns = fatal_ns;
  e.level = Level::Starting;
  count_.store(n + 1, std::memory_order_release);
  return static_cast<ThreadId>(n);
}

fw::Result<ThreadId> Supervisor::findThread(const char* name) const {
  if (name == nullptr) return fw::Status::InvalidArg;
  const uint32_t n = threadCount();
  for (uint32_t i = 0; i < n; ++i) {
    if (std::strncmp(entries_[i].name, name, sizeof entries_[i].name) == 0) return static_cast<ThreadId>(i);
  }
  return fw::Status::InvalidArg;
}

fw::Status Supervisor::addWatchdog(hal::Watchdog& wd, uint32_t timeout_s) {
  if (!setupOpen()) return fw::Status::Busy;
  if (wd_count_ >= kMaxWatchdogs) return fw::Status::NoSpace;
  if (timeout_s == 0) return fw::Status::InvalidArg;
  fw::Result<uint32_t> granted = wd.setTimeout(timeout_s);
  if (!granted.ok()) {
    // Some drivers have a fixed timeout: use the one in force.
    granted = wd.getTimeout();
    if (!granted.ok()) return granted.status();
  }
  WatchdogOut& w = wd_[wd_count_++];
  w.wd = &wd;
  w.timeout_ns = static_cast<int64_t>(granted.value()) * 1'000'000'000;
  const fw::Result<hal::WatchdogBootStatus> boot = wd.bootStatus();
  if (boot.ok() && boot.value().watchdog_reset) boot_watchdog_reset_ = true;
  return fw::Status::Ok;
}

fw::Status Supervisor::setNotifier(hal::ServiceManager& sm) {
  if (!setupOpen()) return fw::Status::Busy;
  const int64_t interval = sm.watchdogIntervalNs();
  if (interval < 0) return fw::Status::InvalidArg;
  sm_ = &sm;
  sd_interval_ns_ = interval;
  return fw::Status::Ok;
}

fw::Status Supervisor::setHeartbeatLine(hal::GpioLine& line) {
  if (!setupOpen()) return fw::Status::Busy;
  hb_line_ = &line;
  return fw::Status::Ok;
}

fw::Status Supervisor::setStatusLed(hal::GpioLine& led) {
  if (!setupOpen()) return fw::Status::Busy;
  led_ = &led;
  return fw::Status::Ok;
}

int64_t Supervisor::supervisionWindowNs() const {
  int64_t w = sd_interval_ns_ > 0 ? sd_interval_ns_ : 0;
  for (uint32_t i = 0; i < wd_count_; ++i) {
    if (w == 0 || wd_[i].timeout_ns < w) w = wd_[i].timeout_ns;
  }
  return w;
}

fw::Status Supervisor::start(int64_t now_ns) {
  if (!setupOpen()) return fw::Status::Busy;
  const uint32_t n = threadCount();
  if (n == 0 || config_.check_period_ns <= 0 || config_.heartbeat_toggle_ns < 0) return fw::Status::InvalidArg;
  int64_t max_fatal = 0;
  for (uint32_t i = 0; i < n; ++i) {
    if (entries_[i].fatal_ns > max_fatal) max_fatal = entries_[i].fatal_ns;
  }
  const int64_t window = supervisionWindowNs();
  // A thread that hangs right after a kick is detected after its fatal threshold, at the next check at the
  // latest; the watchdog must still be counting then, or it would fire on a healthy kiosk.
  if (window > 0 && max_fatal + config_.check_period_ns >= window) return fw::Status::InvalidArg;
  start_ns_ = now_ns;
  sd_next_kick_ns_ = now_ns;
  hb_next_toggle_ns_ = now_ns;
  for (uint32_t i = 0; i < wd_count_; ++i) wd_[i].next_kick_ns = now_ns;
  started_ = true;
  state_ = State::Starting;
  std::snprintf(status_text_, sizeof status_text_, "starting: %u threads supervised%s", static_cast<unsigned>(n),
                boot_watchdog_reset_ ? "; previous boot ended in a watchdog reset" : "");
  publishStatus();
  return fw::Status::Ok;
}

void Supervisor::beat(ThreadId id, int64_t now_ns) {
  if (id >= count_.load(std::memory_order_acquire)) {
    bad_beats_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  Heartbeat& hb = beats_[id];
  if (hb.hung.load(std::memory_order_relaxed)) {
    hb.ignored.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  hb.last_ns.store(now_ns, std::memory_order_relaxed);
  hb.beats.fetch_add(1, std::memory_order_release);  // publishes last_ns to check()
}

void Supervisor::hangThread(ThreadId id) {
  if (id < threadCount()) beats_[id].hung.store(true, std::memory_order_relaxed);
}

void Supervisor::resumeThread(ThreadId id) {
  if (id < threadCount()) beats_[id].hung.store(false, std::memory_order_relaxed);
}

HealthReport Supervisor::check(int64_t now_ns) {
  HealthReport r;
  if (!started_ || stopped_) {
    r.state = State::Stopped;
    return r;
  }
  ++counters_.checks;
  const uint32_t n = threadCount();
  r.threads = static_cast<uint8_t>(n);
  bool any_starting = false;
  Level worst_level = Level::Ok;
  for (uint32_t i = 0; i < n; ++i) {
    Entry& e = entries_[i];
    const Heartbeat& hb = beats_[i];
    Level level;
    int64_t age;
    if (hb.beats.load(std::memory_order_acquire) == 0) {
      age = now_ns - start_ns_;
      level = age > e.fatal_ns ? Level::Fatal : Level::Starting;
    } else {
      age = now_ns - hb.last_ns.load(std::memory_order_relaxed);
      if (age < 0) age = 0;  // beaten after this check read the clock
      level = age > e.fatal_ns ? Level::Fatal : age > e.warn_ns ? Level::Warning : Level::Ok;
    }
    if (level == Level::Warning && (e.level == Level::Ok || e.level == Level::Starting)) {
      ++e.warnings;
      ++counters_.warnings;
    }
    if (level == Level::Fatal && e.level != Level::Fatal) {
      ++e.fatals;
      ++counters_.fatals;
    }
    e.level = level;
    e.age_ns = age;
    if (level == Level::Starting) any_starting = true;
    if (level == Level::Warning) ++r.late;
    if (level == Level::Fatal) ++r.dead;
    if (level == Level::Warning || level == Level::Fatal) {
      if (r.worst < 0 || level > worst_level || (level == worst_level && age > r.worst_age_ns)) {
        r.worst = static_cast<int8_t>(i);
        r.worst_age_ns = age;
        worst_level = level;
      }
    }
  }

  State s = r.dead > 0 ? State::Fault : r.late > 0 ? State::Degraded : any_starting ? State::Starting : State::Ok;
  if (fault_latched_) s = State::Fault;
  if (s == State::Fault && config_.latch_fault) fault_latched_ = true;
  r.state = s;
  r.state_changed = s != state_;
  state_ = s;
  if (r.state_changed) {
    ++counters_.state_changes;
    describe(r);
    publishStatus();
    if (!ready_sent_ && (s == State::Ok || s == State::Degraded)) {
      // Every thread has beaten: start-up is complete.
      ready_sent_ = true;
      if (sm_ != nullptr && sm_->ready() != fw::Status::Ok) ++counters_.output_errors;
    }
  }

  r.kicks_allowed = s != State::Fault;
  if (r.kicks_allowed) {
    kick(now_ns, r);
  } else {
    ++counters_.kicks_withheld;
  }
  driveLed(now_ns, r);
  counters_.bad_beats = bad_beats_.load(std::memory_order_relaxed);
  uint64_t ignored = 0;
  for (uint32_t i = 0; i < n; ++i) ignored += beats_[i].ignored.load(std::memory_order_relaxed);
  counters_.ignored_beats = ignored;
  return r;
}

void Supervisor::kick(int64_t now_ns, HealthReport& r) {
  if (sm_ != nullptr && sd_interval_ns_ > 0 && now_ns >= sd_next_kick_ns_) {
    if (sm_->watchdog() == fw::Status::Ok) {
      ++counters_.systemd_kicks;
      r.systemd_kicked = true;
      sd_next_kick_ns_ = now_ns + sd_interval_ns_ / 2;
    } else {
      ++counters_.output_errors;  // retried at the next check
    }
  }
  for (uint32_t i = 0; i < wd_count_; ++i) {
    WatchdogOut& w = wd_[i];
    if (now_ns < w.next_kick_ns) continue;
    if (w.wd->keepalive() == fw::Status::Ok) {
      ++counters_.watchdog_kicks;
      r.watchdog_kicked = true;
      w.next_kick_ns = now_ns + w.timeout_ns / 2;
    } else {
      ++counters_.output_errors;
    }
  }
  if (hb_line_ != nullptr && now_ns >= hb_next_toggle_ns_) {
    if (hb_line_->set(!hb_level_) == fw::Status::Ok) {
      hb_level_ = !hb_level_;
      ++counters_.heartbeat_toggles;
      r.heartbeat_toggled = true;
      hb_next_toggle_ns_ = now_ns + config_.heartbeat_toggle_ns;
    } else {
      ++counters_.output_errors;
    }
  }
}

void Supervisor::driveLed(int64_t now_ns, HealthReport& r) {
  const int64_t since = now_ns > start_ns_ ? now_ns - start_ns_ : 0;
  const uint32_t slot = static_cast<uint32_t>((since / kLedSlotNs) % 16);
  const bool on = ((ledMask(state_) >> slot) & 1u) != 0;
  r.led_on = on;
  if (led_ == nullptr || led_level_ == static_cast<int8_t>(on)) return;
  if (led_->set(on) == fw::Status::Ok) {
    led_level_ = static_cast<int8_t>(on);
  } else {
    ++counters_.output_errors;  // retried at the next check
  }
}

void Supervisor::describe(const HealthReport& r) {
  const char* worst = r.worst >= 0 ? entries_[static_cast<uint32_t>(r.worst)].name : "";
  switch (r.state) {
    case State::Starting:  // only start() enters it: a thread never returns to Starting
      std::snprintf(status_text_, sizeof status_text_, "starting: %u threads supervised",
                    static_cast<unsigned>(r.threads));
      break;
    case State::Ok:
      std::snprintf(status_text_, sizeof status_text_, "ok: %u threads alive", static_cast<unsigned>(r.threads));
      break;
    case State::Degraded:
      std::snprintf(status_text_, sizeof status_text_, "degraded: %s late %lld ms (%u late)", worst,
                    msOf(r.worst_age_ns), static_cast<unsigned>(r.late));
      break;
    case State::Fault:
      if (r.dead > 0) {
        std::snprintf(status_text_, sizeof status_text_, "fault: %s silent %lld ms, watchdog kicks stopped", worst,
                      msOf(r.worst_age_ns));
      } else {
        std::snprintf(status_text_, sizeof status_text_, "fault: latched, watchdog kicks stopped");
      }
      break;
    case State::Stopped: std::snprintf(status_text_, sizeof status_text_, "stopped"); break;
  }
}

void Supervisor::setNotice(const char* text) { std::snprintf(notice_, sizeof notice_, "%s", text ? text : ""); }

void Supervisor::publishStatus() {
  if (sm_ == nullptr) return;
  const char* text = status_text_;
  char with_notice[sizeof status_text_ + sizeof notice_ + 2];
  if (notice_[0]) {
    std::snprintf(with_notice, sizeof with_notice, "%s; %s", status_text_, notice_);
    text = with_notice;
  }
  if (sm_->status(text) != fw::Status::Ok) ++counters_.output_errors;
}

ThreadHealth Supervisor::thread(ThreadId id) const {
  ThreadHealth t;
  if (id >= threadCount()) return t;
  const Entry& e = entries_[id];
  const Heartbeat& hb = beats_[id];
  std::memcpy(t.name, e.name, sizeof t.name);
  t.warn_ns = e.warn_ns;
  t.fatal_ns = e.fatal_ns;
  t.level = e.level;
  t.age_ns = e.age_ns;
  t.beats = hb.beats.load(std::memory_order_relaxed);
  t.ignored = hb.ignored.load(std::memory_order_relaxed);
  t.warnings = e.warnings;
  t.fatals = e.fatals;
  t.hang_injected = hb.hung.load(std::memory_order_relaxed);
  return t;
}

void Supervisor::shutdown() {
  if (stopped_) return;
  stopped_ = true;
  state_ = State::Stopped;
  std::snprintf(status_text_, sizeof status_text_, "stopping");
  publishStatus();
  if (sm_ != nullptr && sm_->stopping() != fw::Status::Ok) ++counters_.output_errors;
  for (uint32_t i = 0; i < wd_count_; ++i) {
    if (wd_[i].wd->magicClose() != fw::Status::Ok) ++counters_.output_errors;
  }
  if (led_ != nullptr && led_->set(false) != fw::Status::Ok) ++counters_.output_errors;
  led_level_ = 0;
}

}  // namespace rt::health
