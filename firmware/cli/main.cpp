// backreach: the kiosk firmware's command-line tool (firmware runs and maintainer commands).
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "firmware/cli/commands.hpp"

namespace {

const char* const kUsage =
    "usage: backreach COMMAND [options]\n"
    "commands:\n"
    "  run      run the firmware on a board (--board sim: the simulated ToF camera), paced at 45 ms\n"
    "  log      review deadline-miss logs: misses per hour, blame per stage, worst frames, JSON/CSV\n"
    "  sim      run the detection pipeline on the simulated ToF camera; per-frame JSON lines and a summary\n"
    "  detect   run the detection pipeline on a PCD cloud or a depth image; one JSON object\n"
    "  record   record simulated ToF frames (and black-box dumps) while the pipeline runs live; result hash\n"
    "  replay   run a recording through the pipeline, unpaced or paced; per-frame JSON lines and a result hash\n"
    "  render   render the anaglyph scene of a scripted stand-in run headless; Y4M video, PNG snapshots, timings\n"
    "  face     face detection and head position on 8-bit grey images or a folder of frames; JSON with --json\n"
    "  tof      stream N frames from the USB ToF camera through the pipeline; per-frame JSON and driver counters\n"
    "  config   check a configuration file (every error, with its line) or show the effective configuration\n"
    "  calibrate  register the ToF camera to the display: touch the targets shown; writes a new configuration\n"
    "  help     this text\n"
    "`backreach COMMAND --help` describes a command's options.\n";

// The command's exit status, or -1 when `cmd` names none.
int runCommand(const char* cmd, int argc, char** argv) {
  if (!std::strcmp(cmd, "detect")) return cli::cmdDetect(argc, argv);
  if (!std::strcmp(cmd, "sim")) return cli::cmdSim(argc, argv);
  if (!std::strcmp(cmd, "run")) return cli::cmdRun(argc, argv);
  if (!std::strcmp(cmd, "log")) return cli::cmdLog(argc, argv);
  if (!std::strcmp(cmd, "record")) return cli::cmdRecord(argc, argv);
  if (!std::strcmp(cmd, "replay")) return cli::cmdReplay(argc, argv);
  if (!std::strcmp(cmd, "render")) return cli::cmdRender(argc, argv);
  if (!std::strcmp(cmd, "face")) return cli::cmdFace(argc, argv);
  if (!std::strcmp(cmd, "tof")) return cli::cmdTof(argc, argv);
  if (!std::strcmp(cmd, "config")) return cli::cmdConfig(argc, argv);
  if (!std::strcmp(cmd, "calibrate")) return cli::cmdCalibrate(argc, argv);
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || !std::strcmp(argv[1], "help") || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const char* cmd = argv[1];
  const int rc = runCommand(cmd, argc - 2, argv + 2);
  if (rc < 0) {
    std::fprintf(stderr, "backreach: unknown command '%s'\n%s", cmd, kUsage);
    return 2;
  }
  // Output that did not reach its file (a full disk, a write error) is a failure of any command.
  errno = 0;
  if (std::fflush(stdout) != 0 || std::ferror(stdout)) {
    std::fprintf(stderr, "backreach %s: cannot write the output: %s\n", cmd,
                 errno ? std::strerror(errno) : "write error");
    return rc == 0 ? 1 : rc;
  }
  return rc;
}
