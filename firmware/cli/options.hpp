// Command-line parsing for the backreach tool: typed option values with range checks and clear errors,
// and the pipeline's options shared by `detect` and `sim`.
#pragma once

#include <cstdint>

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

}  // namespace cli
