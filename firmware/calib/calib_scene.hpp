// What the display shows during the installer's calibration, as a scene the anaglyph renderer draws (so the
// targets appear in stereo at their depth behind the glass): the current target as a large die, the taken
// ones as small dice, the pending ones as tiny dice, and a notice line with the progress.
#pragma once

#include <cstdint>

#include "firmware/calib/calibration.hpp"
#include "rt_pipeline/scene.hpp"

namespace fw::calib {

inline constexpr float kCurrentTargetSize = 0.030f;  //!< edge of the current target's die (m)
inline constexpr float kTakenTargetSize = 0.012f;
inline constexpr float kPendingTargetSize = 0.006f;

//! Fills `out` (dice and the hand, display coordinates; `hand_display` when `hand`) for the procedure's state
//! at `t_ns`, and writes the notice line (upper case, the renderer's font) into `notice`.
void calibrationScene(const Procedure& pr, int64_t t_ns, bool hand, const rt::HandBox& hand_display,
                      rt::SceneSnapshot& out, char* notice, uint32_t notice_chars);

}  // namespace fw::calib
