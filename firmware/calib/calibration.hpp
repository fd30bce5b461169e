// The installer's calibration: the ToF camera's pose in display coordinates from touched targets.
//
// The display shows a sequence of targets (display coordinates: origin at the panel's centre, x right, y up,
// z behind the glass). The installer holds a fingertip at each; the pipeline's hand box and cloud give the
// fingertip in camera coordinates (fingertipOf: the extreme point of the hand's cloud along the box's long
// axis, on the side the hand reaches towards); once it has been still for a set time (StillnessDetector)
// the target is taken. From the pairs (camera point, display point) fitRigid() finds the camera -> display
// pose by least squares (Eigen's Umeyama method, no scaling), and Procedure drives the whole sequence:
// it asks again for a target whose residual is far above the others and refuses, with a message that says
// what to do, when the targets are too few, too close together or collinear, when the hand was lost or
// kept moving during a target, or when the residual stays too large.
//
// Camera frames are right-handed (x right, y down, z optical axis) and display coordinates left-handed, so
// the camera -> display rotation is a reflection (determinant -1). The fit works in the camera's "upright"
// frame (y flipped, as the configuration's pose convention does) and returns the reflection.
//
// Everything is fixed-capacity (kMaxTargets pairs, no heap; Eigen with fixed sizes), deterministic, and
// free of device types: the command (`backreach calibrate`) owns the camera, pipeline and renderer.
#pragma once

#include <cstdint>
#include <span>

#include "firmware/base/status.hpp"
#include "hal/geometry.hpp"
#include "hal/tof_frame.hpp"
#include "rt_pipeline/types.hpp"

namespace rt {
class PixelStage;
}

namespace fw::calib {

inline constexpr uint32_t kMaxTargets = 32;
inline constexpr uint32_t kMessageChars = 320;

// ---- Target layout --------------------------------------------------------------------------------------
struct LayoutParams {
  float width_m = 0.60f;  //!< the display's visible area
  float height_m = 0.34f;
  float margin = 0.15f;  //!< fraction of each side left free (targets in the inner 70%)
  uint32_t columns = 3;
  uint32_t rows = 3;
  //! A depth guide behind the display: targets at depth_near_m and depth_far_m (alternating over the grid,
  //! each depth with the whole grid). Without one the targets lie on the glass (z = glass_z_m).
  bool depth_guide = false;
  float depth_near_m = 0.15f;
  float depth_far_m = 0.25f;
  float glass_z_m = 0.0f;
};

//! Fills `out` with the targets (display coordinates) row by row: columns x rows on the glass, or twice
//! that with a depth guide (the near grid, then the far grid). Returns the count; 0 when the layout does
//! not fit (more than out.size() targets, fewer than 2 columns or rows, non-positive sizes).
uint32_t layoutTargets(const LayoutParams& p, std::span<hal::Vec3> out);

// ---- Refusals -------------------------------------------------------------------------------------------
enum class Refusal : uint8_t {
  None = 0,
  TooFewTargets,     //!< fewer than the minimum of targets (or taken pairs)
  TooClose,          //!< the targets span too little space
  Collinear,         //!< the targets lie (nearly) on one line
  HandLost,          //!< the hand left the view during a target, too often
  HandMoved,         //!< the fingertip never stayed still long enough at a target
  ResidualTooLarge,  //!< the fit's residual stays above the limit after the retakes
  NotConverged,      //!< the SVD found no unique rotation (degenerate input)
};
const char* refusalName(Refusal r);

// ---- Fingertip ------------------------------------------------------------------------------------------
//! The fingertip of the hand whose points are those of `cloud` with `labels[i] == which` (all when labels is
//! null): the extreme point along the box's long axis on the side where the axis points along `reach`
//! (camera coordinates; the direction the hand reaches in, e.g. the display's +z as the configured pose
//! sees it). To damp the noise of the single extreme point, it is the mean of the points whose projection
//! is within `band_m` of the extreme one (at least one point). With `finger_radius_m` > 0 the point is
//! corrected for the finger's rounded end as the camera (at the origin) sees it: the extreme visible point of
//! a cap of that radius lies on its silhouette, short of the cap's extreme along the axis; the correction
//! moves it there. False when no point matches.
bool fingertipOf(std::span<const rt::Point> cloud, const uint32_t* labels, uint32_t which, const rt::HandBox& box,
                 hal::Vec3 reach, float band_m, float finger_radius_m, hal::Vec3& tip);

//! The robust fingertip: the finger's rounded end fitted as a sphere of known radius to the points of its cap.
//! A single extreme point is noisy (depth noise, mixed pixels at the silhouette, the outlier removal eroding
//! the thin end unevenly from frame to frame) and it lies on the camera-facing side of the cap, millimetres
//! short of the tip and towards the camera by an amount that changes with the viewing angle. Here:
//! the extreme along the long axis (reach side) is taken after skipping the `skip_extreme` farthest points;
//! the cap is the points within `band_m` of it along the axis and `lateral_m` of it across (the neighbouring
//! fingers end a few millimetres short but 18 mm or more to the side); a sphere of radius `finger_radius_m` is
//! fitted to them (Gauss-Newton on |p - c| - r, points whose residual exceeds `trim_m` dropped after the first
//! iterations); the tip is the centre plus the radius along the axis.
struct FingertipParams {
  float finger_radius_m = 0.009f;
  float band_m = 0.009f;
  float lateral_m = 0.013f;
  uint32_t skip_extreme = 2;
  float trim_m = 0.003f;
  uint32_t min_points = 6;  //!< fewer cap points: no fingertip this frame
};
inline constexpr uint32_t kMaxCapPoints = 512;
//! The frame a down-sampled cloud came from. The cap is a few square centimetres of a finger seen mostly
//! from behind: at 0.33 m a 173-pixel focal length gives a 1.9 mm pixel, and the part of the cap beyond the
//! sphere's centre that the camera sees is some 70 mm^2, about 19 pixels; at the cloud's stride of 2 (a hand
//! and forearm near the camera cover more pixels than the point budget) a point stands for 14 mm^2 and only
//! 4 or 5 are left, too few for the fit. With a source whose stride is above 1, the cap is gathered from the
//! frame's foreground pixels around the finger end's pixel instead (a window of the cap's size at its
//! depth), every pixel, as the camera sampled it. The extreme and the box still come from the cloud.
struct CapSource {
  hal::TofFrameView frame{};               //!< the frame the cloud was sampled from (x, y, z, intrinsics)
  const rt::PixelStage* pixels = nullptr;  //!< its pixel stage: each cloud point's pixel, the foreground
  uint32_t stride = 1;                     //!< the cloud's down-sampling stride (1: the cloud is used)
};
inline constexpr int kMaxCapWindowPx = 64;  //!< most pixels from the extreme's pixel to the window's edge
//! False when there are fewer than min_points cap points or the fit does not converge. `cap_points` (may be
//! null) receives the points the fit kept. `source` (may be null): the cap at the frame's full resolution.
bool fingertipCap(std::span<const rt::Point> cloud, const uint32_t* labels, uint32_t which, const rt::HandBox& box,
                  hal::Vec3 reach, const FingertipParams& p, hal::Vec3& tip, uint32_t* cap_points = nullptr,
                  const CapSource* source = nullptr);

// ---- Stillness --------------------------------------------------------------------------------------------
//! Decides when a fingertip has been held still: every sample within radius_m of the hold's running mean for
//! hold_ns. O(1) memory (a sum and a count); the mean of the hold is the taken point. Up to `max_strays`
//! consecutive samples outside the radius are dropped without ending the hold (a frame whose fingertip
//! estimate jumped to another finger's end); one more is a move.
class StillnessDetector {
 public:
  enum class Event : uint8_t { None, Started, Moved, Still };
  StillnessDetector(float radius_m, int64_t hold_ns, uint32_t min_samples, uint32_t max_strays = 0)
      : radius_m_(radius_m), hold_ns_(hold_ns), min_samples_(min_samples), max_strays_(max_strays) {}
  //! One fingertip sample at time t_ns. Started: a new hold began (first sample, or after reset());
  //! Moved: the sample left the radius, a new hold began from it; Still: the hold lasted hold_ns with at
  //! least min_samples samples (mean() is the held point; the detector then starts over on the next sample).
  Event add(int64_t t_ns, hal::Vec3 p);
  void reset() { n_ = 0, strays_ = 0; }
  bool holding() const { return n_ > 0; }
  uint32_t samples() const { return n_; }
  hal::Vec3 mean() const;
  //! Fraction of the hold time done, 0..1.
  float progress(int64_t t_ns) const;

 private:
  float radius_m_;
  int64_t hold_ns_;
  uint32_t min_samples_;
  uint32_t max_strays_;
  uint32_t strays_ = 0;
  uint32_t n_ = 0;
  double sx_ = 0, sy_ = 0, sz_ = 0;
  int64_t t0_ = 0;
};

// ---- The rigid fit ------------------------------------------------------------------------------------------
struct FitLimits {
  uint32_t min_pairs = 6;
  float min_spread_m = 0.10f;   //!< the largest distance between two display points must reach this
  float min_planarity = 0.15f;  //!< second over first singular value of the centred points (0: a line)
};

struct Fit {
  hal::Pose camera_to_display{};  //!< rotation with determinant -1
  float rms_mm = 0;
  float worst_mm = 0;
  uint32_t worst_index = 0;
  uint32_t pairs = 0;
  float residual_mm[kMaxTargets] = {};
};

//! Least-squares camera -> display pose from `cam[i]` (camera coordinates) to `disp[i]` (display coordinates).
//! Refuses (InvalidArg with `refusal` set and `message` filled) for too few pairs, too little spread or
//! collinear points (checked on both sides), or a degenerate SVD.
fw::Status fitRigid(std::span<const hal::Vec3> cam, std::span<const hal::Vec3> disp, const FitLimits& lim, Fit& out,
                    Refusal& refusal, char (&message)[kMessageChars]);

//! Distance between poses: translation (mm) and the angle of R_a R_b^T (degrees).
struct PoseDelta {
  hal::Vec3 translation_mm{};
  float distance_mm = 0;
  float angle_deg = 0;
};
PoseDelta poseDelta(const hal::Pose& a, const hal::Pose& b);

// ---- The procedure ----------------------------------------------------------------------------------------
struct ProcedureParams {
  FitLimits limits{};
  float still_radius_m = 0.010f;   //!< the fingertip stays within this of its mean...
  float hold_s = 1.0f;             //!< ...for this long
  uint32_t min_samples = 8;        //!< and at least this many frames
  uint32_t max_strays = 0;         //!< consecutive samples outside the radius dropped without ending the hold
  float lost_s = 0.5f;             //!< a hand missing this long during a hold: the hold is lost
  uint32_t max_attempts = 4;       //!< holds lost per target before HandLost
  float target_timeout_s = 20.0f;  //!< no still hold at a target within this: HandMoved (or HandLost)
  //! Gate with the configured pose: a hold whose point the prior maps farther than this from the target is
  //! not taken (someone resting a hand elsewhere). 0: off.
  float prior_gate_m = 0.15f;
  float max_rms_mm = 5.0f;      //!< the fit's RMS must stay at or below this
  float outlier_factor = 3.0f;  //!< a residual above factor x the median of the others...
  float outlier_min_mm = 4.0f;  //!< ...and above this is an outlier: that target is asked again
  uint32_t max_retakes = 3;     //!< retakes in all before ResidualTooLarge
};

class Procedure {
 public:
  enum class Event : uint8_t {
    None,
    HoldStarted,    //!< a fingertip appeared at the current target; the hold time runs
    Moved,          //!< the fingertip moved: the hold starts over
    Lost,           //!< the hand left the view during a hold
    FarFromTarget,  //!< a still hold far from the target (prior pose): not taken
    Taken,          //!< the current target was taken (taken() says which); the next one is current
    Retake,         //!< the fit found an outlier: that target is current again
    Done,           //!< every target taken and the fit accepted: fit() holds the result
    Refused,        //!< refusal() and message() say why and what to do
  };

  //! `targets` (display coordinates) are copied; `prior` is the configured camera -> display pose.
  Procedure(const ProcedureParams& p, std::span<const hal::Vec3> targets, const hal::Pose& prior);

  //! Checks the layout before any frame (TooFew / TooClose / Collinear); Ok or InvalidArg with the refusal.
  fw::Status checkLayout();

  //! One frame: `hand` with its fingertip `tip` (camera coordinates), or no hand.
  Event feed(int64_t t_ns, bool hand, hal::Vec3 tip);

  uint32_t current() const { return current_; }
  uint32_t targets() const { return n_; }
  hal::Vec3 target(uint32_t i) const { return targets_[i]; }
  bool isTaken(uint32_t i) const { return taken_[i]; }
  uint32_t takenCount() const;
  uint32_t lastTaken() const { return last_taken_; }
  hal::Vec3 measured(uint32_t i) const { return measured_[i]; }
  float holdProgress(int64_t t_ns) const { return still_.progress(t_ns); }
  uint32_t retakes() const { return retakes_; }
  bool finished() const { return state_ != State::Collecting; }
  const Fit& fit() const { return fit_; }
  Refusal refusal() const { return refusal_; }
  const char* message() const { return message_; }

 private:
  enum class State : uint8_t { Collecting, Done, Refused };
  Event refuse(Refusal r);
  Event solve();
  void startTarget(uint32_t i, int64_t t_ns);

  ProcedureParams p_;
  hal::Pose prior_;
  hal::Vec3 targets_[kMaxTargets]{};
  hal::Vec3 measured_[kMaxTargets]{};
  bool taken_[kMaxTargets]{};
  uint32_t n_ = 0;
  uint32_t current_ = 0;
  uint32_t last_taken_ = 0;
  uint32_t attempts_ = 0;
  uint32_t retakes_ = 0;
  bool target_started_ = false;
  int64_t target_t0_ = 0;
  int64_t last_seen_ = 0;
  bool ever_seen_ = false;
  bool moved_ = false;
  float far_mm_ = 0;  // the last still hold's distance from the target under the prior (0: none)
  StillnessDetector still_;
  State state_ = State::Collecting;
  Fit fit_{};
  Refusal refusal_ = Refusal::None;
  char message_[kMessageChars] = {};
};

}  // namespace fw::calib
