// Command-line parsing for the backreach tool: typed option values with range checks and clear errors,
// the options several commands share (--frames, --seed, --paced, --unpaced, --quiet, --board, --config, --json),
// the pipeline's options, and the one option loop every command runs.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstring>

#include "rt_pipeline/types.hpp"

namespace cli {

//! A cursor over argv with typed readers. Every failure prints "backreach <cmd>: <what>" to stderr and
//! returns false; the command then exits with status 2.
class Args {
 public:
  Args(const char* cmd, int argc, char** argv) : cmd_(cmd), argc_(argc), argv_(argv) {}
  bool done() const { return i_ >= argc_; }
  const char* peek() const { return argv_[i_]; }
  const char* next() { return argv_[i_++]; }
  //! The value following option `opt` (already consumed).
  bool str(const char* opt, const char*& out);
  bool u32(const char* opt, uint32_t& out, uint32_t lo, uint32_t hi);
  bool f32(const char* opt, float& out, float lo, float hi);
  //! Comma-separated floats, exactly n of them.
  bool floats(const char* opt, float* out, int n);
  bool fail(const char* fmt, ...) __attribute__((format(printf, 2, 3)));
  const char* cmd() const { return cmd_; }

 private:
  const char* cmd_;
  int argc_;
  char** argv_;
  int i_ = 0;
};

//! Parses one pipeline option at `opt` if it is one. Returns 1 when consumed, 0 when not a pipeline
//! option, -1 on a bad value (already reported).
int parsePipelineOption(Args& a, const char* opt, rt::PipelineParams& p);
//! Help text for the pipeline options.
extern const char* const kPipelineOptionsHelp;

//! The options several commands take, each with one meaning everywhere. A command names the ones it takes in
//! `accepts` and sets the defaults (and --frames' range) before parsing.
struct CommonOptions {
  enum : uint32_t {
    kFrames = 1,
    kSeed = 2,
    kPaced = 4,
    kUnpaced = 8,
    kQuiet = 16,
    kBoard = 32,
    kConfig = 64,
    kJson = 128
  };
  uint32_t accepts = 0;
  uint32_t frames = 0;  //!< --frames N, in frames_min..frames_max
  uint32_t frames_min = 1, frames_max = 100'000'000;
  uint32_t seed = 1;             //!< --seed S: the simulated camera's noise
  bool paced = false;            //!< --paced / --unpaced: one frame every 45 ms, or as fast as possible
  bool quiet = false;            //!< --quiet: no per-frame or progress lines
  const char* board = nullptr;   //!< --board NAME
  const char* config = nullptr;  //!< --config FILE
  bool json = false;             //!< --json: machine-readable output
};

//! Parses one common option at `opt` if `c.accepts` names it: 1 consumed, 0 not one, -1 a bad value (reported).
int parseCommonOption(Args& a, const char* opt, CommonOptions& c);

//! The option loop of a command: --help/-h prints `usage` (and the pipeline options' help when `pipeline` is
//! given); then, for each option, the common ones `common.accepts` names, the command's own (`own(opt)`: 1
//! consumed, 0 not one of its options, -1 a bad value, already reported), the pipeline options when
//! `pipeline` is given; anything else is an unknown option. Returns -1 when every argument was read, else the
//! exit status the command returns at once: 0 after --help, 2 on a usage error.
template <class Own>
int parseOptions(Args& a, CommonOptions& common, rt::PipelineParams* pipeline, const char* usage, Own&& own) {
  while (!a.done()) {
    const char* o = a.next();
    if (!std::strcmp(o, "--help") || !std::strcmp(o, "-h")) {
      std::fputs(usage, stdout);
      if (pipeline) std::fputs(kPipelineOptionsHelp, stdout);
      return 0;
    }
    int r = parseCommonOption(a, o, common);
    if (r == 0) r = own(o);
    if (r == 0 && pipeline) r = parsePipelineOption(a, o, *pipeline);
    if (r == 0) a.fail("unknown option '%s' (see backreach %s --help)", o, a.cmd());
    if (r <= 0) return 2;
  }
  return -1;
}

}  // namespace cli
