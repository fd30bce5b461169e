// The last good configuration (last_good.hpp). Start-up only: plain stdio and the heap are fine here.
#include "firmware/config/last_good.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

namespace fw::config {
namespace {

constexpr size_t kMaxCopyBytes = 1u << 20;  // as loadConfig: a configuration is a few kB

bool slurp(const char* path, std::string& out) {
  out.clear();
  FILE* f = std::fopen(path, "rb");
  if (!f) return false;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0 && out.size() <= kMaxCopyBytes) out.append(buf, n);
  const bool ok = !std::ferror(f) && out.size() <= kMaxCopyBytes;
  std::fclose(f);
  return ok;
}

bool tryLoad(const char* path, StartupConfig& out, ConfigSource source) {
  auto c = std::make_unique<LoadedConfig>();
  fw::ErrorText errors[4];
  uint32_t n = 0;
  if (loadConfig(path, *c, errors, 4, &n) != Status::Ok) {
    for (uint32_t i = 0; i < n; ++i) std::fprintf(stderr, "backreach: fallback %s\n", errors[i].text);
    return false;
  }
  out.config = *c;
  out.source = source;
  std::snprintf(out.used_path, sizeof out.used_path, "%s", path);
  return true;
}

}  // namespace

const char* configSourceName(ConfigSource s) {
  switch (s) {
    case ConfigSource::File: return "file";
    case ConfigSource::LastGood: return "last good";
    case ConfigSource::Packaged: return "packaged defaults";
    case ConfigSource::BuiltIn: return "built-in defaults";
  }
  return "?";
}

Status loadForStartup(const char* path, const char* state_dir, const char* packaged, StartupConfig& out) {
  out.n_errors = 0;
  out.notice[0] = 0;
  out.used_path[0] = 0;
  auto c = std::make_unique<LoadedConfig>();
  out.file_status = loadConfig(path, *c, out.errors, 16, &out.n_errors);
  if (out.file_status == Status::Ok) {
    out.config = *c;
    out.source = ConfigSource::File;
    std::snprintf(out.used_path, sizeof out.used_path, "%s", path ? path : "");
    return Status::Ok;
  }
  std::string last;
  if (state_dir && state_dir[0]) last = std::string(state_dir) + "/" + kLastGoodName;
  if (!last.empty() && access(last.c_str(), F_OK) == 0 && tryLoad(last.c_str(), out, ConfigSource::LastGood)) {
  } else if (tryLoad(packaged ? packaged : kPackagedConfig, out, ConfigSource::Packaged)) {
  } else {
    out.config = LoadedConfig{};
    out.source = ConfigSource::BuiltIn;
  }
  std::snprintf(out.notice, sizeof out.notice, "CONFIG %s DOES NOT LOAD (%u ERROR%s): RUNNING ON THE %s",
                path ? path : "?", out.n_errors, out.n_errors == 1 ? "" : "S",
                out.source == ConfigSource::LastGood   ? "LAST GOOD ONE"
                : out.source == ConfigSource::Packaged ? "PACKAGED DEFAULTS"
                                                       : "BUILT-IN DEFAULTS");
  return Status::Ok;
}

Status saveLastGood(const char* path, const char* state_dir, fw::ErrorText* why) {
  if (why) why->clear();
  if (!path || !state_dir || !state_dir[0]) return Status::InvalidArg;
  std::string bytes, old;
  if (!slurp(path, bytes)) {
    return fw::fail(why, Status::IoError, "cannot read %s: %s", path, std::strerror(errno));
  }
  const std::string dst = std::string(state_dir) + "/" + kLastGoodName;
  if (slurp(dst.c_str(), old) && old == bytes) return Status::Ok;  // already kept
  if (!writeFileAtomically(dst.c_str(), bytes.data(), bytes.size()))
    return fw::fail(why, Status::IoError, "cannot write %s: %s", dst.c_str(), std::strerror(errno));
  return Status::Ok;
}

bool sameFile(const char* a, const char* b) {
  if (a == nullptr || b == nullptr) return false;
  if (!std::strcmp(a, b)) return true;
  struct stat sa, sb;
  return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

bool writeFileAtomically(const char* path, const void* data, size_t n) {
  const std::string tmp = std::string(path) + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  bool ok = f != nullptr;
  if (ok) ok = std::fwrite(data, 1, n, f) == n;
  if (f) ok = (std::fflush(f) == 0) && ok && fsync(fileno(f)) == 0;
  if (f && std::fclose(f) != 0) ok = false;
  if (ok) ok = std::rename(tmp.c_str(), path) == 0;
  if (!ok) {
    const int e = errno;
    (void)std::remove(tmp.c_str());
    errno = e;
  }
  return ok;
}

const char* stateDir(const char* option) {
  if (option && option[0]) return option;
  const char* env = std::getenv("BACKREACH_STATE_DIR");
  if (env && env[0]) return env;
  struct stat st {};
  if (stat(kDefaultStateDir, &st) == 0 && S_ISDIR(st.st_mode)) return kDefaultStateDir;
  return nullptr;
}

const char* packagedConfig() {
  const char* env = std::getenv("BACKREACH_PACKAGED_CONFIG");
  return env && env[0] ? env : kPackagedConfig;
}

}  // namespace fw::config
