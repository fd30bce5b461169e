// Why the firmware is starting (start_cause.hpp). Start-up and shutdown only: plain stdio.
#include "firmware/config/start_cause.hpp"

#include <dirent.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "firmware/config/last_good.hpp"

namespace fw::config {
namespace {

constexpr uint32_t kCardReset = 0x20;  // WDIOF_CARDRESET (<linux/watchdog.h>): the last reboot was the card's

// The first line of `path` into buf without its newline; false when it cannot be read.
bool readLine(const char* path, char* buf, size_t n) {
  FILE* f = std::fopen(path, "r");
  if (f == nullptr) return false;
  const bool ok = std::fgets(buf, static_cast<int>(n), f) != nullptr;
  std::fclose(f);
  if (!ok) return false;
  buf[std::strcspn(buf, "\r\n")] = '\0';
  return true;
}

// STATE_DIR/run-state := text, atomically (last_good.hpp's writer).
bool writeRecord(const char* dir, const char* text) {
  char path[512];
  if (std::snprintf(path, sizeof path, "%s/%s", dir, kRunStateName) >= static_cast<int>(sizeof path)) return false;
  return writeFileAtomically(path, text, std::strlen(text));
}

// The first watchdog under `root` whose bootstatus has WDIOF_CARDRESET.
void readWatchdogs(const char* root, StartCause& out) {
  DIR* d = opendir(root);
  if (d == nullptr) return;
  while (const dirent* e = readdir(d)) {
    if (std::strncmp(e->d_name, "watchdog", 8) != 0) continue;
    char path[512], line[64];
    std::snprintf(path, sizeof path, "%s/%s/bootstatus", root, e->d_name);
    if (!readLine(path, line, sizeof line)) continue;
    const unsigned long flags = std::strtoul(line, nullptr, 0);
    if ((flags & kCardReset) == 0) continue;
    out.watchdog_reset = true;
    char identity[48] = "";
    std::snprintf(path, sizeof path, "%s/%s/identity", root, e->d_name);
    (void)readLine(path, identity, sizeof identity);
    std::snprintf(out.watchdog, sizeof out.watchdog, "%.12s%s%.18s", e->d_name, identity[0] ? " " : "", identity);
    break;
  }
  closedir(d);
}

}  // namespace

const char* previousRunName(PreviousRun p) {
  switch (p) {
    case PreviousRun::None: return "none";
    case PreviousRun::Clean: return "clean";
    case PreviousRun::Unclean: return "unclean";
    case PreviousRun::UncleanBoot: return "unclean-boot";
  }
  return "?";
}

Status recordStart(const char* state_dir, uint32_t pid, StartCause& out, const StartCausePaths& paths) {
  out = StartCause{};
  readWatchdogs(paths.watchdog_sysfs ? paths.watchdog_sysfs : kWatchdogSysfs, out);
  char boot[64] = "";
  (void)readLine(paths.boot_id ? paths.boot_id : kBootIdPath, boot, sizeof boot);
  const bool have_dir = state_dir != nullptr && state_dir[0] != '\0';
  if (have_dir) {
    char path[512], line[160] = "";
    std::snprintf(path, sizeof path, "%s/%s", state_dir, kRunStateName);
    if (readLine(path, line, sizeof line)) {
      char prev_boot[64] = "";
      unsigned prev_pid = 0;
      if (std::strcmp(line, "stopped") == 0) {
        out.previous = PreviousRun::Clean;
      } else if (std::sscanf(line, "running %63s %u", prev_boot, &prev_pid) == 2) {
        out.previous_pid = prev_pid;
        out.previous = (boot[0] && std::strcmp(prev_boot, boot) == 0) ? PreviousRun::Unclean : PreviousRun::UncleanBoot;
      } else {
        out.previous = PreviousRun::Unclean;  // a cut record: the previous run did not stop cleanly
      }
    }
  }
  const char* what = "";
  char buf[120] = "";
  switch (out.previous) {
    case PreviousRun::None:
      what = have_dir ? "first start (no record of a previous run)" : "no state directory: previous run unknown";
      break;
    case PreviousRun::Clean: what = "restart after a clean stop"; break;
    case PreviousRun::Unclean:
      std::snprintf(
          buf, sizeof buf,
          "the previous run (pid %u, this boot) ended without a clean stop: killed, crashed or stopped by the watchdog",
          out.previous_pid);
      what = buf;
      break;
    case PreviousRun::UncleanBoot:
      what = "the previous boot ended while the firmware ran (power cut, panic or reset)";
      break;
  }
  std::snprintf(out.text, sizeof out.text, "start cause: %s%s%s%s", what,
                out.watchdog_reset ? "; hardware watchdog " : "", out.watchdog,
                out.watchdog_reset ? " reports a watchdog reset (WDIOF_CARDRESET)" : "");
  if (!have_dir) return Status::Ok;
  char rec[128];
  std::snprintf(rec, sizeof rec, "running %s %u\n", boot[0] ? boot : "unknown-boot", pid);
  return writeRecord(state_dir, rec) ? Status::Ok : Status::IoError;
}

Status recordCleanStop(const char* state_dir) {
  if (state_dir == nullptr || state_dir[0] == '\0') return Status::Ok;
  return writeRecord(state_dir, "stopped\n") ? Status::Ok : Status::IoError;
}

}  // namespace fw::config
