// backreach config: check a configuration file (every error, with its line) and show the effective
// configuration as TOML (firmware/config/CONFIG.md).
#include <cstdio>
#include <cstring>
#include <memory>

#include "firmware/cli/commands.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/config/config_file.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach config check FILE   check FILE: \"FILE: ok\" and a summary (exit 0), or every error (exit 1)\n"
    "       backreach config show [FILE]  the effective configuration as TOML (the defaults without FILE)\n"
    "The keys, units, ranges and defaults: firmware/config/CONFIG.md.\n";

constexpr uint32_t kMaxErrors = 64;

// Loads `path` into `c`, printing every error to stderr; false on failure.
bool load(const char* path, fw::config::LoadedConfig& c) {
  auto errors = std::make_unique<fw::ErrorText[]>(kMaxErrors);
  uint32_t n = 0;
  const fw::Status s = fw::config::loadConfig(path, c, errors.get(), kMaxErrors, &n);
  if (s == fw::Status::Ok) return true;
  for (uint32_t i = 0; i < n; ++i) std::fprintf(stderr, "%s\n", errors[i].text);
  std::fprintf(stderr, "%s: %u error%s (%s)\n", path, n, n == 1 ? "" : "s", fw::statusName(s));
  return false;
}

const char* orNone(const char* s) { return s && s[0] ? s : "none"; }

void summary(const fw::config::LoadedConfig& c) {
  const fw::config::BoardSettings& b = c.board;
  static constexpr const char* kOutputs[] = {"none", "headless", "kms"};
  const uint32_t out = static_cast<uint32_t>(b.display);
  char frames[32];
  if (c.frames) std::snprintf(frames, sizeof frames, "%u frames", c.frames);
  else std::snprintf(frames, sizeof frames, "until stopped");
  std::printf("board %s, %s, %s; display %s %.3fx%.3f m; webcam %s; watchdog %s; deadline log %s; black box %s\n",
              c.board_name, frames, c.paced ? "paced" : "unpaced", out < 3 ? kOutputs[out] : "?",
              static_cast<double>(b.display_width_m), static_cast<double>(b.display_height_m), orNone(c.webcam_device),
              orNone(c.watchdog_device), orNone(c.deadline_log), orNone(c.blackbox_dir));
}

}  // namespace

int cmdConfig(int argc, char** argv) {
  // The words after `config`: the subcommand and its FILE (a third is counted, to be refused).
  const char* words[2] = {nullptr, nullptr};
  uint32_t n = 0;
  Args a("config", argc, argv);
  CommonOptions common;  // config takes none of the common options
  const int prc = parseOptions(a, common, nullptr, kUsage, [&](const char* o) {
    if (o[0] == '-' && o[1] != '\0') return 0;  // an unknown option
    if (n < 2) words[n] = o;
    ++n;
    return 1;
  });
  if (prc >= 0) return prc;
  if (n == 0) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  const char* file = n >= 2 ? words[1] : nullptr;
  // The configuration is a few kB: on the heap, once.
  auto c = std::make_unique<fw::config::LoadedConfig>();
  if (!std::strcmp(words[0], "check")) {
    if (n != 2) {
      std::fprintf(stderr, "backreach config: check takes one FILE\n%s", kUsage);
      return 2;
    }
    if (!load(file, *c)) return 1;
    std::printf("%s: ok\n", file);
    summary(*c);
    return 0;
  }
  if (!std::strcmp(words[0], "show")) {
    if (n > 2) {
      std::fprintf(stderr, "backreach config: show takes at most one FILE\n%s", kUsage);
      return 2;
    }
    if (file && !load(file, *c)) return 1;
    fw::config::writeConfig(*c, stdout);
    return std::fflush(stdout) == 0 ? 0 : 1;
  }
  std::fprintf(stderr, "backreach config: unknown subcommand '%s'\n%s", words[0], kUsage);
  return 2;
}

}  // namespace cli
