// A scripted viewer for the simulated board: a deterministic head path in front of the display that stands
// in for the webcam and face tracker, producing rt::EyePositions.
//
// The head (the point between the eyes) sways left-right, bobs a little and steps closer and back, as a
// person at a kiosk does, with a pause where the viewer stands still and a stretch where the viewer walks
// away (no face: the eyes ease back to the default viewing position, tracked = 0). Time t (ns) alone
// decides the output; no state, no allocation.
#pragma once

#include <cstdint>

#include "firmware/base/latest_slot.hpp"
#include "hal/geometry.hpp"
#include "rt_pipeline/scene.hpp"

namespace drv::sim {

struct SimViewerConfig {
  hal::Vec3 centre{0.0f, 0.02f, -0.60f};  //!< mean head position (display coordinates, m)
  float sway_m = 0.12f;                   //!< left-right amplitude
  float bob_m = 0.02f;                    //!< up-down amplitude
  float depth_m = 0.10f;                  //!< closer/further amplitude
  float ipd_m = 0.063f;
  int64_t loop_ns = 20'000'000'000;        //!< the script repeats every 20 s
  int64_t still_from_ns = 12'000'000'000;  //!< 12..14 s: standing still
  int64_t away_from_ns = 16'000'000'000;   //!< 16..18 s: no viewer
  int64_t away_to_ns = 18'000'000'000;
};

class SimViewer {
 public:
  explicit SimViewer(const SimViewerConfig& c = {}) : c_(c) {}
  //! The head at time t (display coordinates); present = false while the viewer is away.
  hal::Vec3 head(int64_t t_ns, bool* present) const;
  //! The eyes at time t (default viewing position while away, tracked = 0).
  rt::EyePositions eyes(int64_t t_ns) const;
  //! Publishes eyes(t_ns) into the renderer's slot.
  void publish(int64_t t_ns, fw::LatestSlot<rt::EyePositions>& slot) const { slot.publish(eyes(t_ns)); }
  const SimViewerConfig& config() const { return c_; }

 private:
  SimViewerConfig c_;
};

}  // namespace drv::sim
