// The GLES scene renderer: dice with pips on the table, the hand's two spheres (pink), the hand box as a
// wireframe and the selected cluster's points (the debug view), and a small maintainer overlay (render and
// executive frame times, deadline misses, tracking state). Two off-axis views per frame (one per eye,
// projection.hpp), composed as a red/cyan anaglyph:
//   - ColourMask (default): the left view is drawn with glColorMask(R), the right one with (G, B) into the
//     same framebuffer; nothing else is needed.
//   - Dubois: each view goes to its own texture and a full-screen pass applies Dubois' least-squares
//     red/cyan matrices (out = clamp(ML * left + MR * right)).
//   - LeftOnly / RightOnly: one eye's view in full colour (maintainer and test views).
//
// Memory and time: every GL object, mesh and CPU buffer is created in init(); render() makes no heap
// allocation in this code (counted in tests/render; what Mesa does inside GL calls is measured there and
// documented in render/README.md). Work per frame is bounded by the snapshot's fixed capacities. render()
// ends with a GPU fence and a bounded wait on it (RenderConfig::gpu_wait_ns), never an unbounded glFinish.
//
// Bad input never crashes: a die, circle or point with a non-finite value is skipped and counted; an eye
// position the projection cannot use (behind the panel, not finite) falls back to the default viewing
// position and is counted.
#pragma once

#include <cstdint>
#include <memory>

#include "firmware/base/error_text.hpp"
#include "hal/clock.hpp"
#include "render/anaglyph.hpp"
#include "render/projection.hpp"
#include "render/surface.hpp"
#include "rt_pipeline/scene.hpp"

namespace render {

struct RenderConfig {
  ScreenCorners screen = centredPanel(kDefaultPanelWidthM, kDefaultPanelHeightM);
  ClipRange clip{};
  AnaglyphMode anaglyph = AnaglyphMode::ColourMask;
  //! When > 0 the two eyes are placed this far apart (metres), centred on the midpoint of the tracked
  //! pair, along its left-to-right direction; when 0 the tracked positions are used as they come.
  float eye_separation_m = 0.064f;
  bool overlay = true;   //!< the maintainer overlay
  bool hand_box = true;  //!< the hand box as a wireframe
  bool points = true;    //!< the debug points
  bool table = true;     //!< the table top
  float point_size_px = 3.0f;
  uint32_t overlay_scale = 2;  //!< screen pixels per font pixel
  float clear_rgb[3] = {0.0f, 0.0f, 0.0f};
  int64_t gpu_wait_ns = 40'000'000;  //!< bound on the wait for the frame's GPU fence
  //! A standing notice shown as the overlay's fourth line, wrapped at a space onto a fifth when wider than
  //! the screen (e.g. the kiosk runs on its last good configuration); null or "" for none. The string
  //! must outlive the renderer.
  const char* notice = nullptr;
};

//! InvalidArg with a static explanation for a configuration render() could not honour.
fw::Status validate(const RenderConfig& c, fw::ErrorText* why);

struct FrameStats {
  int64_t submit_ns = 0;  //!< CPU time issuing the frame's GL commands
  int64_t total_ns = 0;   //!< from the start of render() until the GPU fence signalled
  uint32_t draw_calls = 0;
  uint32_t gl_errors = 0;  //!< GL errors seen this frame (each is also counted in Counters)
  bool gpu_timeout = false;
  fw::Status present = fw::Status::Ok;  //!< what the surface's present() said about this frame
  PresentStats present_stats{};
};

//! Running counters since init(): what a maintainer looks at when the picture looks wrong.
struct RenderCounters {
  uint64_t frames = 0;
  uint64_t gl_errors = 0;
  uint64_t gpu_timeouts = 0;    //!< frames whose bounded GPU wait ran out (the next frame waits for them)
  uint64_t gpu_busy_drops = 0;  //!< frames not drawn because the one before was still on the GPU
  uint64_t bad_eyes = 0;        //!< frames whose eye positions were unusable (default eyes drawn)
  uint64_t bad_items = 0;       //!< dice / circles / points skipped for non-finite values
  uint64_t clamped_counts = 0;  //!< snapshots whose counts exceeded the capacities (clamped)
  uint32_t last_gl_error = 0;
  uint64_t present_failures = 0;  //!< frames the surface did not present (timeouts and errors)
  PresentCounters display{};      //!< the surface's own counters (KMS: flips, flip/mode-set errors)
};

class Renderer {
 public:
  explicit Renderer(hal::Clock& clock);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  //! Compiles the shaders and creates meshes, buffers and (Dubois) eye targets for `surface`, whose GL
  //! context must be current. The surface must outlive the renderer.
  fw::Status init(const RenderConfig& cfg, Surface& surface, fw::ErrorText* err);
  //! Releases the GL objects (the context must still be current).
  void shutdown();

  //! Draws one anaglyph frame of `scene` for `eyes` into the surface's framebuffer and presents it (the
  //! surface's present(): a page flip on KMS). Not Ok when a GL error was seen, the GPU wait ran out or the
  //! surface did not present the frame (its status; counted in counters().present_failures).
  fw::Status render(const rt::SceneSnapshot& scene, const rt::EyePositions& eyes, FrameStats* stats);

  //! Switches the anaglyph mode (all modes' resources exist after init()).
  void setMode(AnaglyphMode m);
  void setOverlay(bool on);
  const RenderConfig& config() const;
  const RenderCounters& counters() const;
  //! The eye positions the last frame used, after the separation rule and any fallback.
  rt::EyePositions lastEyes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace render
