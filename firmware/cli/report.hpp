// JSON pieces shared by the tool's commands: hand boxes, stage counts, stage timings, summaries.
#pragma once

#include <cstdint>
#include <cstdio>
#include <deque>
#include <vector>

#include "firmware/cli/json.hpp"
#include "rt_pipeline/types.hpp"

namespace cli {

void writeBox(Json& j, const char* key, const rt::HandBox& b);
void writeCounts(Json& j, const rt::StageCounts& c);
//! The head of a frame's JSON line as sim, replay and tof print it: `seq_key` with the frame's number, t_ms,
//! state, the reason when no hand was detected, the stage counts, the boxes when a hand is reported. The
//! caller has begun the line's object and ends it.
void writeFrameHead(Json& j, const char* seq_key, const rt::FrameResult& r);
//! "rejected": the clusters the choice passed over and why (nothing when there were none).
void writeRejected(Json& j, const rt::FrameResult& r);
//! Opens "time_us" with each stage's time and the total in microseconds; the caller may add to it, and ends it.
void beginFrameTimes(Json& j, const rt::FrameResult& r);

//! A group of counters, each named once with its JSON key and its words in the text line, written by two
//! formatters (JSON, text). A counter shows in the views its mask names, so one table serves every report
//! of the same counters (a command's JSON summary, its text summary, a progress line).
class Counters {
 public:
  //! The views: the full JSON (every counter the driver keeps), a command's exit summary as JSON (`run`, `sim`,
  //! `replay`), its text, a progress line, a short text line. A command picks the one it writes.
  enum View : uint8_t { kJson = 1, kRunJson = 2, kText = 4, kProgress = 8, kShort = 16 };
  static constexpr uint8_t kAll = 0xff;
  //! How a value reads in the text: multiplied by `scale`; its JSON value is the value itself.
  struct Unit {
    double scale;
  };
  static constexpr Unit kPercent{100.0};  //!< a fraction as a percentage
  static constexpr Unit kMilli{1e3};      //!< metres as millimetres, seconds as milliseconds
  static constexpr Unit kCenti{1e2};      //!< metres as centimetres
  //! `text`: a printf format with one conversion for the value (%llu, %s, %.1f...; a text-scaled count is a
  //! double); null: JSON only. `key` null: text only. `sep`: what stands before it in the text line.
  Counters& u(uint8_t views, const char* key, const char* text, uint64_t v, const char* sep = ", ");
  //! A count shown in the text as a double, v * scale (bytes as MB...).
  Counters& scaled(uint8_t views, const char* key, const char* text, uint64_t v, double scale, const char* sep = ", ");
  Counters& f(uint8_t views, const char* key, const char* text, double v, const char* sep = ", ");
  //! A double shown in the text in another unit, v * unit.scale (a fraction as a percentage, metres as mm...).
  Counters& f(uint8_t views, const char* key, const char* text, double v, Unit unit, const char* sep = ", ");
  Counters& s(uint8_t views, const char* key, const char* text, const char* v, const char* sep = ", ");
  Counters& b(uint8_t views, const char* key, bool v);
  //! The counters of `view` as key/value pairs of the current object (`object` null) or of a new one.
  void writeJson(Json& j, uint8_t view, const char* object = nullptr) const;
  //! The counters of `view` as one run of text (no newline).
  void writeText(FILE* f, uint8_t view) const;

 private:
  enum class Kind : uint8_t { U64, Scaled, F64, Str, Bool };
  struct Entry {
    uint8_t views;
    Kind kind;
    const char* key;
    const char* text;
    const char* sep;
    uint64_t u;
    double f;
    const char* s;
    double scale;  //!< the text's factor (Scaled, F64)
  };
  Counters& add(const Entry& e);
  static constexpr uint32_t kMax = 32;
  Entry e_[kMax];
  uint32_t n_ = 0;
};

//! One part of a command's exit summary: a table of counters, one text line (its lead and tail around the
//! table's text) and its place in the JSON object (the top level, an object, or an element of an array; parts
//! in a row with the same name share it). A part may show in one of the two only.
struct SummaryPart {
  enum Place : uint8_t { kTop, kObject, kArrayItem };
  Counters rows;
  Place place = kTop;
  const char* name = nullptr;
  bool text = true, json = true;
  char lead[640] = "  ";
  char tail[320] = "";
};

//! A command's exit summary, in the order of its text lines; the JSON lists the same parts in the same order.
//! The text writes each part's Counters::kText view, the JSON its Counters::kRunJson view.
class Summary {
 public:
  SummaryPart& add(SummaryPart::Place place = SummaryPart::kTop, const char* name = nullptr);
  //! Each part that shows in the text as one line.
  void writeText(FILE* f) const;
  //! The parts' JSON into the current object.
  void writeJson(Json& j) const;

 private:
  std::deque<SummaryPart> parts_;  // a part added keeps its place (the tables are filled after add)
};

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
