// ResultHash: the one figure that says two runs of the pipeline gave the same results. It folds every
// frame's results (sequence, state, reasons, counts and all hand-box fields, floats by their bit patterns;
// never a time: neither the stage timings nor the capture time) into a 64-bit FNV-1a hash. `run`, `record`, `replay` and `sim` print it
// as `result_hash`, over every frame the pipeline processed (with a hand or not), so a run and the replay of
// its recording print the same number.
#pragma once

#include <cstdint>

#include "rt_pipeline/types.hpp"

namespace rt {

class ResultHash {
 public:
  void add(const FrameResult& r);
  uint64_t value() const { return h_; }
  uint32_t frames() const { return n_; }

 private:
  void bytes(const void* p, uint32_t n);
  void f(float v);
  void u(uint32_t v) { bytes(&v, 4); }
  void box(const HandBox& b);
  uint64_t h_ = 0xcbf29ce484222325ull;
  uint32_t n_ = 0;
};

}  // namespace rt
