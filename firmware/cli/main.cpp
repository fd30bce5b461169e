// backreach: the kiosk firmware's command-line tool (firmware runs and maintainer commands).
#include <cstdio>
#include <cstring>

#include "firmware/cli/commands.hpp"

namespace {

const char* const kUsage =
    "usage: backreach COMMAND [options]\n"
    "commands:\n"
    "  sim      run the detection pipeline on the simulated ToF camera; per-frame JSON lines and a summary\n"
    "  detect   run the detection pipeline on a PCD cloud or a depth image; one JSON object\n"
    "  help     this text\n"
    "`backreach COMMAND --help` describes a command's options.\n";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "help") || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const char* cmd = argv[1];
  if (!std::strcmp(cmd, "detect")) return cli::cmdDetect(argc - 2, argv + 2);
  if (!std::strcmp(cmd, "sim")) return cli::cmdSim(argc - 2, argv + 2);
  std::fprintf(stderr, "backreach: unknown command '%s'\n%s", cmd, kUsage);
  return 2;
}
