// JSON pieces shared by the tool's commands: hand boxes, stage counts, stage timings, summaries.
#pragma once

#include <cstdint>
#include <vector>

#include "firmware/cli/json.hpp"
#include "rt_pipeline/types.hpp"

namespace cli {

void writeBox(Json& j, const char* key, const rt::HandBox& b);
void writeCounts(Json& j, const rt::StageCounts& c);

//! Per-stage timing samples over repeated runs or frames; reports median, p99 and max in microseconds.
class StageTimes {
 public:
  void add(const rt::FrameResult& r);
  void write(Json& j, const char* key) const;
  double medianUs(int stage) const;  //!< stage == rt::kStageCount: the total
  size_t samples() const { return total_.size(); }

 private:
  std::vector<int64_t> ns_[rt::kStageCount];
  std::vector<int64_t> total_;
};

//! Percentile (0..1) of a sample, by sorting a copy (nearest rank).
double percentile(std::vector<double> v, double q);

}  // namespace cli
