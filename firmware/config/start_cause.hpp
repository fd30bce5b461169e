// Why the firmware is starting: the first start, a restart after a clean stop, a restart after a run that
// ended without one (killed, crashed, or stopped by systemd's watchdog) on the same boot, or a start after a
// boot that ended while the firmware ran (power cut, kernel panic, hardware watchdog reset), with what the
// hardware watchdogs report (sysfs `bootstatus`, readable while systemd holds the device).
//
// The record is one line in STATE_DIR/run-state ("running BOOT_ID PID" while the firmware runs, "stopped"
// after a clean stop), written to a temporary file, synced and renamed. Start-up and shutdown only: plain stdio.
#pragma once

#include <cstdint>

#include "firmware/base/status.hpp"

namespace fw::config {

inline constexpr const char* kRunStateName = "run-state";
inline constexpr const char* kWatchdogSysfs = "/sys/class/watchdog";
inline constexpr const char* kBootIdPath = "/proc/sys/kernel/random/boot_id";

enum class PreviousRun : uint8_t {
  None,         //!< no record: the first start with this state directory
  Clean,        //!< the previous run stopped cleanly
  Unclean,      //!< the previous run, on this boot, ended without a clean stop
  UncleanBoot,  //!< the previous boot ended while the firmware ran
};
const char* previousRunName(PreviousRun p);

struct StartCause {
  PreviousRun previous = PreviousRun::None;
  uint32_t previous_pid = 0;
  bool watchdog_reset = false;  //!< a hardware watchdog reports that it reset the board (WDIOF_CARDRESET)
  char watchdog[32] = "";       //!< which one (its sysfs name and identity)
  char text[240] = "";          //!< one line for the journal: "start cause: ..."
};

struct StartCausePaths {
  const char* watchdog_sysfs = kWatchdogSysfs;  //!< directory of watchdogN/{bootstatus,identity}
  const char* boot_id = kBootIdPath;            //!< this boot's id
};

//! Reads the previous run's record and the watchdogs' boot status into `out`, then records this run as
//! running. `state_dir` null or "": only the watchdogs are read (out.previous stays None) and nothing is
//! written. IoError when the record cannot be written (out is filled all the same).
Status recordStart(const char* state_dir, uint32_t pid, StartCause& out, const StartCausePaths& paths = {});

//! Records a clean stop (the next start reads PreviousRun::Clean).
Status recordCleanStop(const char* state_dir);

}  // namespace fw::config
