// Runs one of the tool's subcommands in the test's own process (an emulator's ioctl handler lives there)
// with its stdout captured in a temporary file; the lines it printed come back, the exit status is returned.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace clitest {

//! `cmd(args...)` with stdout captured into `lines` (cleared first). Returns its exit status, -1 when no
//! temporary file could be made. `args` are the command's options (argv[0] is the first option, as the
//! subcommands take them).
inline int captureStdout(int (*cmd)(int, char**), std::vector<std::string> args, std::vector<std::string>& lines) {
  char path[] = "/tmp/backreach_cli_capture_XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) return -1;
  std::fflush(stdout);
  const int saved = dup(STDOUT_FILENO);
  dup2(fd, STDOUT_FILENO);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  const int rc = cmd(static_cast<int>(argv.size()), argv.data());
  std::fflush(stdout);
  dup2(saved, STDOUT_FILENO);
  close(saved);
  close(fd);
  lines.clear();
  if (FILE* f = std::fopen(path, "r")) {
    static char buf[1 << 17];  // a run's summary line is long
    while (std::fgets(buf, sizeof buf, f)) lines.emplace_back(buf);
    std::fclose(f);
  }
  unlink(path);
  return rc;
}

}  // namespace clitest
