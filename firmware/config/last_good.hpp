// The last good configuration: a kiosk whose configuration file does not load (a bad edit, a cut copy)
// starts anyway, on the configuration it last started with, instead of failing every start until
// systemd's start limit reboots it in a loop with a blank display.
//
// After a start that succeeded with a file, the firmware keeps a copy of that file's bytes in its state
// directory (STATE_DIR/last-good.toml, written to a temporary file and renamed, so a power cut leaves the
// old copy or the new one). When the configured file does not load, startup takes, in this order: that
// copy, the packaged defaults (/usr/share/backreach/backreach.toml), the built-in defaults. The file's
// errors and the choice are reported (stderr: the journal under systemd; STATUS=; the display's overlay),
// and the start is not a failed one. `backreach config check` still fails on the file.
#pragma once

#include <cstddef>
#include <cstdint>

#include "firmware/base/status.hpp"
#include "firmware/config/config_file.hpp"

namespace fw::config {

inline constexpr const char* kDefaultStateDir = "/var/lib/backreach";
inline constexpr const char* kPackagedConfig = "/usr/share/backreach/backreach.toml";
inline constexpr const char* kLastGoodName = "last-good.toml";

enum class ConfigSource : uint8_t { File, LastGood, Packaged, BuiltIn };
const char* configSourceName(ConfigSource s);

struct StartupConfig {
  LoadedConfig config{};
  ConfigSource source = ConfigSource::BuiltIn;
  char used_path[kMaxPathChars] = "";  //!< the file the configuration came from ("" for the built-in defaults)
  fw::ErrorText errors[16]{};          //!< the configured file's errors when it did not load
  uint32_t n_errors = 0;
  Status file_status = Status::Ok;  //!< what loading the configured file gave
  //! One line for STATUS= and the overlay when the configured file did not load ("" otherwise).
  char notice[160] = "";
};

//! Loads `path`; when it does not load, falls back as described above. `state_dir` null or "": no last
//! good copy is looked for; `packaged` null: kPackagedConfig. Ok whenever a configuration was chosen (a
//! fallback included); the configured file's status is in out.file_status.
Status loadForStartup(const char* path, const char* state_dir, const char* packaged, StartupConfig& out);

//! Keeps the bytes of `path` (a file that loaded and started) as STATE_DIR/last-good.toml, unless the
//! copy already holds the same bytes. IoError (with `why`) when the directory cannot be written.
Status saveLastGood(const char* path, const char* state_dir, fw::ErrorText* why);

//! Writes `n` bytes to `path` atomically: PATH.tmp written, flushed and synced, then renamed over `path`, so
//! a power cut leaves the old file or the new one. False on failure (errno says why; no temporary file is
//! left). The state directory's files (the last good copy, the run-state record) are written with it.
bool writeFileAtomically(const char* path, const void* data, size_t n);

//! True when `a` and `b` are the same file (the same device and inode) or the same name; false when either is
//! null. The calibrations write their result beside the configuration, never over it.
bool sameFile(const char* a, const char* b);

//! The state directory to use: `option` when given, else $BACKREACH_STATE_DIR, else kDefaultStateDir
//! when that directory exists (the package creates it), else null (no last good copy is kept).
const char* stateDir(const char* option);
//! The packaged defaults: $BACKREACH_PACKAGED_CONFIG when set (tests), else kPackagedConfig.
const char* packagedConfig();

}  // namespace fw::config
