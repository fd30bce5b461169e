// The configuration file (firmware/config: the syntax recogniser, then toml++ 3.3.0 with its assertions
// on, then the schema): any file loads or gives errors, each "FILE:LINE:COL: ..." or "FILE: ...", and never
// aborts. A file that loads, printed as `backreach config show` prints it, loads again to the same values:
// printing that gives the same text.
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "firmware/config/config_file.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

std::string show(const fw::config::LoadedConfig& c) {
  char* buf = nullptr;
  size_t len = 0;
  FILE* m = open_memstream(&buf, &len);
  if (!m) return {};
  fw::config::writeConfig(c, m);
  std::fclose(m);
  std::string s(buf, len);
  std::free(buf);
  return s;
}

}  // namespace

FUZZ_ENTRY(fuzzConfig) {
  if (size > (64u << 10)) return 0;
  static char path[64] = "";
  if (!path[0]) std::snprintf(path, sizeof path, "/tmp/backreach-fuzz-cfg-%d.toml", static_cast<int>(getpid()));
  FILE* f = std::fopen(path, "wb");
  if (!f) return 0;
  const bool wrote = std::fwrite(data, 1, size, f) == size;
  std::fclose(f);
  if (!wrote) return 0;
  auto c = std::make_unique<fw::config::LoadedConfig>();
  fw::ErrorText errors[8];
  uint32_t n = 0;
  const fw::Status s = fw::config::loadConfig(path, *c, errors, 8, &n);
  std::remove(path);
  if (s != fw::Status::Ok) {
    FUZZ_CHECK(n >= 1);
    for (uint32_t i = 0; i < n; ++i) FUZZ_CHECK(std::strncmp(errors[i].text, path, std::strlen(path)) == 0);
    return 0;
  }
  const std::string shown = show(*c);
  FUZZ_CHECK(!shown.empty());
  auto again = std::make_unique<fw::config::LoadedConfig>();
  const fw::Status s2 = fw::config::parseConfig(shown.c_str(), "shown.toml", *again, errors, 8, &n);
  if (s2 != fw::Status::Ok) std::fprintf(stderr, "%s\n%s\n", shown.c_str(), n ? errors[0].text : "");
  FUZZ_CHECK(s2 == fw::Status::Ok);
  FUZZ_CHECK(show(*again) == shown);
  return 0;
}
