// Health supervision (F Prime's Health pattern): every thread has a heartbeat it bumps; once per frame the
// executive calls Supervisor::check() on the RT thread, which grades each heartbeat against the thread's
// warning and fatal thresholds and, ONLY while no thread is Fatal, kicks the watchdogs:
//   - systemd: WATCHDOG=1 at half the interval WATCHDOG_USEC grants (READY=1 once every thread has beaten,
//     STATUS= text on every state change, STOPPING=1 at shutdown),
//   - /dev/watchdog (hal::Watchdog): keepalive at half the granted timeout (magic close at shutdown),
//   - a GPIO heartbeat line for an external watchdog chip: toggled on every check (or at a set period).
// A status LED shows Starting / Ok / Degraded / Fault as blink patterns (health_config.hpp).
//
// A hung or dead thread stops all kicks within its fatal threshold plus one check period; start() refuses
// thresholds that would not fit inside the shortest watchdog period, so such a thread always stops the kicks
// within one watchdog period and the board resets. A single slow frame only makes a heartbeat late
// (Warning, LED degraded) and the kicks continue. A Fault latches until restart (config.latch_fault).
//
// Threads: registerThread()/add*/set*/start() at start-up (one thread); beat() from any thread at any
// time (lock-free, wait-free: two atomic stores); check() from the RT thread only. No heap allocation
// anywhere (all storage is inside the object); check() loops over at most kMaxThreads and makes at most
// one call per output.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "hal/gpio.hpp"
#include "hal/service_manager.hpp"
#include "hal/watchdog.hpp"
#include "rt_pipeline/health/health_config.hpp"

namespace rt::health {

using ThreadId = uint8_t;

//! One thread's grade at the last check.
enum class Level : uint8_t {
  Starting,  //!< has not beaten yet, and its fatal threshold since start() has not passed
  Ok,
  Warning,  //!< heartbeat older than warn_ns: late (kicks continue)
  Fatal,    //!< heartbeat older than fatal_ns: hung or dead (kicks stop)
};

//! The supervisor's overall state.
enum class State : uint8_t {
  Starting,  //!< some thread has not beaten yet (none Fatal); kicks continue
  Ok,        //!< every thread Ok
  Degraded,  //!< some thread Warning, none Fatal; kicks continue
  Fault,     //!< some thread Fatal (or was, when latched): every kick withheld
  Stopped,   //!< before start() or after shutdown(): nothing is kicked
};

const char* levelName(Level l);
const char* stateName(State s);

struct SupervisorConfig {
  //! How often the executive calls check() (its frame period); part of the start() validation.
  int64_t check_period_ns = cfg::kFramePeriodNs;
  //! Least time between two toggles of the heartbeat line; 0: toggle on every check.
  int64_t heartbeat_toggle_ns = 0;
  //! A Fault stays a Fault (no kicks) even if the thread beats again: the reset is the recovery.
  bool latch_fault = true;
};

//! A thread's heartbeat and grade (a copy, for logs and tests).
struct ThreadHealth {
  char name[kThreadNameChars + 1] = {};
  int64_t warn_ns = 0;
  int64_t fatal_ns = 0;
  Level level = Level::Starting;
  int64_t age_ns = 0;     //!< heartbeat age at the last check (since start() if it never beat)
  uint64_t beats = 0;     //!< beats accepted
  uint64_t ignored = 0;   //!< beats swallowed by an injected hang
  uint32_t warnings = 0;  //!< times it entered Warning
  uint32_t fatals = 0;    //!< times it entered Fatal
  bool hang_injected = false;
};

//! What one check() found and did; small and trivially copyable, for the executive's log.
struct HealthReport {
  State state = State::Stopped;
  bool state_changed = false;
  uint8_t threads = 0;
  uint8_t late = 0;   //!< threads at Warning
  uint8_t dead = 0;   //!< threads at Fatal
  int8_t worst = -1;  //!< the thread furthest past its thresholds (-1: none late)
  int64_t worst_age_ns = 0;
  bool kicks_allowed = false;  //!< false: a Fault withholds every kick
  bool systemd_kicked = false;
  bool watchdog_kicked = false;
  bool heartbeat_toggled = false;
  bool led_on = false;
};

//! Running totals since construction.
struct HealthCounters {
  uint64_t checks = 0;
  uint64_t kicks_withheld = 0;  //!< checks in which a Fault withheld the kicks
  uint64_t systemd_kicks = 0;   //!< WATCHDOG=1 sent
  uint64_t watchdog_kicks = 0;  //!< hardware keepalives (all watchdogs)
  uint64_t heartbeat_toggles = 0;
  uint64_t warnings = 0;       //!< a thread entered Warning
  uint64_t fatals = 0;         //!< a thread entered Fatal
  uint64_t output_errors = 0;  //!< a kick, LED write or notification failed
  uint64_t state_changes = 0;
  uint64_t bad_beats = 0;      //!< beat() with an id that was never registered
  uint64_t ignored_beats = 0;  //!< beats swallowed by an injected hang (all threads)
};

class Supervisor {
 public:
  explicit Supervisor(const SupervisorConfig& config = {});
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  // ---- start-up (one thread, before start()) ------------------------------------------------------
  //! Adds a supervised thread. InvalidArg: no name, warn_ns <= 0 or fatal_ns <= warn_ns; NoSpace: full;
  //! Busy: already started.
  fw::Result<ThreadId> registerThread(const char* name, int64_t warn_ns, int64_t fatal_ns);
  fw::Result<ThreadId> registerThread(const ThreadThresholds& t) {
    return registerThread(t.name, t.warn_ns, t.fatal_ns);
  }
  //! The id of a registered thread by name (for fault injection by name). InvalidArg if unknown.
  fw::Result<ThreadId> findThread(const char* name) const;
  //! Arms `wd` with `timeout_s` and reads back the granted timeout and the boot status. The granted
  //! timeout bounds the thresholds (see start()). NoSpace: full; Busy: already started.
  fw::Status addWatchdog(hal::Watchdog& wd, uint32_t timeout_s = kDefaultHwWatchdogTimeoutS);
  fw::Status setNotifier(hal::ServiceManager& sm);
  fw::Status setHeartbeatLine(hal::GpioLine& line);
  fw::Status setStatusLed(hal::GpioLine& led);
  //! Validates and begins supervising at `now_ns`: InvalidArg when no thread is registered or when the
  //! largest fatal threshold plus one check period does not fit in the shortest watchdog period (the
  //! granted /dev/watchdog timeout, WATCHDOG_USEC); Busy when called twice. Sends STATUS=starting (which
  //! says so when the previous boot ended in a watchdog reset); the first check() sends the first kicks.
  fw::Status start(int64_t now_ns);

  // ---- any thread ----------------------------------------------------------------------------------
  //! The thread `id` is alive at `now_ns` (its monotonic clock). Lock-free, no allocation.
  void beat(ThreadId id, int64_t now_ns);
  //! Fault injection: from now on thread `id`'s beats are ignored, as if it hung; resumeThread() undoes it.
  void hangThread(ThreadId id);
  void resumeThread(ThreadId id);

  // ---- RT thread, once per frame -------------------------------------------------------------------
  HealthReport check(int64_t now_ns);
  //! Clean shutdown: STOPPING=1, magic close of every watchdog, LED off. Kicks end here.
  void shutdown();

  // ---- introspection (RT thread or after it stopped) -----------------------------------------------
  State state() const { return state_; }
  uint32_t threadCount() const { return count_.load(std::memory_order_acquire); }
  ThreadHealth thread(ThreadId id) const;
  const HealthCounters& counters() const { return counters_; }
  //! The shortest watchdog period among the outputs (0: none), and the kick periods derived from it.
  int64_t supervisionWindowNs() const;
  int64_t systemdKickPeriodNs() const { return sd_interval_ns_ / 2; }
  int64_t watchdogKickPeriodNs(uint32_t i) const { return i < wd_count_ ? wd_[i].timeout_ns / 2 : 0; }
  //! A hardware watchdog reported at start-up that the previous boot ended in a watchdog reset.
  bool previousBootWasWatchdogReset() const { return boot_watchdog_reset_; }
  //! The STATUS= text last sent (also without a notifier), without the notice.
  const char* statusText() const { return status_text_; }
  //! A standing notice appended to every STATUS= text ("STATE; NOTICE"), e.g. that the kiosk runs on its
  //! last good configuration; copied (cut at 159 characters). Set before start(); "" or null clears it.
  void setNotice(const char* text);
  const char* notice() const { return notice_; }

 private:
  struct alignas(64) Heartbeat {
    std::atomic<int64_t> last_ns{0};
    std::atomic<uint64_t> beats{0};
    std::atomic<uint64_t> ignored{0};
    std::atomic<bool> hung{false};
  };
  struct Entry {
    char name[kThreadNameChars + 1] = {};
    int64_t warn_ns = 0;
    int64_t fatal_ns = 0;
    Level level = Level::Starting;
    int64_t age_ns = 0;
    uint32_t warnings = 0;
    uint32_t fatals = 0;
  };
  struct WatchdogOut {
    hal::Watchdog* wd = nullptr;
    int64_t timeout_ns = 0;  // granted timeout
    int64_t next_kick_ns = 0;
  };

  void kick(int64_t now_ns, HealthReport& r);
  void driveLed(int64_t now_ns, HealthReport& r);
  void describe(const HealthReport& r);
  void publishStatus();
  bool setupOpen() const { return !started_ && !stopped_; }

  SupervisorConfig config_;
  std::array<Heartbeat, kMaxThreads> beats_{};
  std::array<Entry, kMaxThreads> entries_{};
  std::atomic<uint32_t> count_{0};
  std::atomic<uint64_t> bad_beats_{0};

  std::array<WatchdogOut, kMaxWatchdogs> wd_{};
  uint32_t wd_count_ = 0;
  hal::ServiceManager* sm_ = nullptr;
  int64_t sd_interval_ns_ = 0;
  int64_t sd_next_kick_ns_ = 0;
  hal::GpioLine* hb_line_ = nullptr;
  bool hb_level_ = false;
  int64_t hb_next_toggle_ns_ = 0;
  hal::GpioLine* led_ = nullptr;
  int8_t led_level_ = -1;  // -1: never written

  State state_ = State::Stopped;
  bool started_ = false;
  bool stopped_ = false;
  bool fault_latched_ = false;
  bool ready_sent_ = false;
  bool boot_watchdog_reset_ = false;
  int64_t start_ns_ = 0;
  HealthCounters counters_{};
  char status_text_[128] = "stopped";
  char notice_[160] = "";
};

}  // namespace rt::health
