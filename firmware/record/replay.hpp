// Replayer: a recording through the detection pipeline, frame by frame, with the configuration it was
// recorded with. Deterministic: the pipeline's results depend only on the frames and the parameters (its
// clock feeds the stage timings alone), so the same recording gives bit-identical hand boxes on every run
// of the same build, and a recording of a live run reproduces that run's hand boxes.
//
// rt::ResultHash (rt_pipeline/result_hash.hpp) folds every frame's results into the figure two runs compare.
//
// Physics: with enablePhysics(), every frame's result also steps the physics stage (the wall of dice), as the
// firmware does; its state hash is reported beside the pipeline's (ResultHash stays the pipeline's alone, so
// it compares with live pipeline runs).
#pragma once

#include <cstdint>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/base/error_text.hpp"
#include "firmware/base/status.hpp"
#include "firmware/io/file_bytes.hpp"
#include "firmware/record/reader.hpp"
#include "rt_pipeline/physics/physics_stage.hpp"
#include "rt_pipeline/pipeline.hpp"
#include "rt_pipeline/result_hash.hpp"

namespace fw::rec {

//! One finding of checkBuild(): how the recording's build differs from this one and what that means.
struct BuildNote {
  enum class Level : uint8_t { Note, Warning, Refuse };
  Level level = Level::Note;
  const char* what = "";  //!< "arch", "fp_rules", "firmware", "config", "stamp"
  char text[256] = {};
};
struct BuildCheck {
  static constexpr uint32_t kMaxNotes = 5;
  BuildNote notes[kMaxNotes];
  uint32_t count = 0;
  bool refuse() const;  //!< a Refuse note: the replay would not show what the kiosk did
};
//! Compares the recording's BILD stamp with this build (its version, architecture, floating-point rules and
//! its encoding of the recorded configuration). Different floating-point rules: Refuse. Another firmware
//! version or configuration: Warning (the results may differ for that reason alone). Another architecture
//! with the same rules: Warning, saying that the results are bit-identical (by construction and by test). No stamp (a file
//! older than format 1.1): Warning (nothing to check against).
BuildCheck checkBuild(const RecordingReader& rd);
const char* buildNoteLevelName(BuildNote::Level l);

class Replayer {
 public:
  Replayer();
  ~Replayer();
  //! Opens the recording and builds the pipeline from its configuration (BadData when the recorded
  //! configuration does not validate, with the parameter named).
  Status open(const char* path, fw::ErrorText* err);
  //! Reads the next chunk. A frame runs through the pipeline: `is_frame` true and `r` its result (folded
  //! into hash()). NotReady at the clean end; BadData/IoError for damage (err says where; the frames before
  //! it were all replayed).
  Status step(ReadItem& item, rt::FrameResult& r, bool& is_frame, fw::ErrorText* err);

  //! Steps the physics stage with every replayed frame (call after open()). InvalidArg for a bad config.
  Status enablePhysics(const rt::phys::PhysicsConfig& c, fw::ErrorText* why);
  //! Null when physics is not enabled.
  const rt::phys::PhysicsStage* physics() const { return physics_.get(); }

  const RecordingReader& reader() const { return reader_; }
  const rt::ResultHash& hash() const { return hash_; }

 private:
  RecordingReader reader_;
  drv::PosixClock clock_;
  std::unique_ptr<rt::Pipeline> pipeline_;
  std::unique_ptr<rt::phys::PhysicsStage> physics_;
  rt::ResultHash hash_;
};

}  // namespace fw::rec
