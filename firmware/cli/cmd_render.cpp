// backreach render: the anaglyph renderer on a scripted stand-in run, headless (Mesa's surfaceless EGL
// platform, llvmpipe where there is no GPU). The stand-in scene is a wall of dice a scripted hand knocks
// over, seen by a scripted swaying viewer (render/standin.hpp). Writes a Y4M video (--video) and/or PNG
// snapshots (--png DIR), and prints one JSON line per frame with the render time, then a summary with
// medians, p99 and max.
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/report.hpp"
#include "firmware/io/png.hpp"
#include "render/egl_headless.hpp"
#include "render/renderer.hpp"
#include "render/standin.hpp"
#include "render/y4m_writer.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach render [options]\n"
    "  --frames N       frames to render (default 620: one loop of the scripted run, 27.9 s at 45 ms)\n"
    "  --size WxH       image size (default 800x480, the kiosk panel)\n"
    "  --video FILE     write a Y4M video (BT.601, 200/9 fps: one frame per executive period)\n"
    "  --chroma 420|444 Y4M chroma subsampling (default 420)\n"
    "  --png DIR        write PNG snapshots into DIR (created if missing)\n"
    "  --png-every K    snapshot every K-th frame (default 60)\n"
    "  --anaglyph MODE  mask (default: colour masks), dubois (least-squares matrices), left, right (one eye)\n"
    "  --eye-sep M      eye separation in metres (default 0.064; 0 keeps the tracked positions)\n"
    "  --panel W,H      panel size in metres (default 0.480,0.288), centred, in the plane z = 0\n"
    "  --no-overlay     no maintainer overlay\n"
    "  --no-box         no hand-box wireframe\n"
    "  --no-points      no debug points\n"
    "  --quiet          no per-frame lines, only the summary\n";

// Each frame's times in ms.
struct RenderTimes {
  std::vector<double> total, submit, readback;
};

void writeStats(Json& j, const char* key, const std::vector<double>& v) {
  j.beginObject(key);
  j.kv("median", percentile(v, 0.5)).kv("p99", percentile(v, 0.99)).kv("max", percentile(v, 1.0));
  j.endObject();
}

// The command's options: the surface, the renderer and the outputs.
struct RenderOptions {
  uint32_t png_every = 60;
  render::HeadlessConfig hc;
  render::RenderConfig rc;
  const char* video = nullptr;
  const char* png_dir = nullptr;
  render::Chroma chroma = render::Chroma::C420;
  CommonOptions common;
  bool readback() const { return video != nullptr || png_dir != nullptr; }
};

// One render option at `o` (see kUsage): 1 consumed, 0 not one of them, -1 a bad value (reported).
int parseRenderOption(Args& a, const char* o, RenderOptions& ro) {
  bool ok = true;
  const char* s = nullptr;
  render::RenderConfig& rc = ro.rc;
  if (!std::strcmp(o, "--size")) {
    ok = a.str(o, s);
    unsigned w = 0, h = 0;
    char tail = 0;
    if (ok && (std::sscanf(s, "%ux%u%c", &w, &h, &tail) != 2 || w < 16 || h < 16 || w > 4096 || h > 4096))
      ok = a.fail("--size: '%s' is not WxH with 16..4096 per side", s);
    ro.hc.width = w;
    ro.hc.height = h;
  } else if (!std::strcmp(o, "--video")) ok = a.str(o, ro.video);
  else if (!std::strcmp(o, "--chroma")) {
    ok = a.str(o, s);
    if (ok && !std::strcmp(s, "420")) ro.chroma = render::Chroma::C420;
    else if (ok && !std::strcmp(s, "444")) ro.chroma = render::Chroma::C444;
    else if (ok) ok = a.fail("--chroma: '%s' is not 420 or 444", s);
  } else if (!std::strcmp(o, "--png")) ok = a.str(o, ro.png_dir);
  else if (!std::strcmp(o, "--png-every")) ok = a.u32(o, ro.png_every, 1, 1'000'000);
  else if (!std::strcmp(o, "--anaglyph")) {
    ok = a.str(o, s);
    if (!ok) {
    } else if (!std::strcmp(s, "mask")) rc.anaglyph = render::AnaglyphMode::ColourMask;
    else if (!std::strcmp(s, "dubois")) rc.anaglyph = render::AnaglyphMode::Dubois;
    else if (!std::strcmp(s, "left")) rc.anaglyph = render::AnaglyphMode::LeftOnly;
    else if (!std::strcmp(s, "right")) rc.anaglyph = render::AnaglyphMode::RightOnly;
    else ok = a.fail("--anaglyph: '%s' is not mask, dubois, left or right", s);
  } else if (!std::strcmp(o, "--eye-sep")) ok = a.f32(o, rc.eye_separation_m, 0.0f, 0.2f);
  else if (!std::strcmp(o, "--panel")) {
    float wh[2] = {0, 0};
    ok = a.floats(o, wh, 2);
    if (ok && (!(wh[0] >= 0.01f && wh[0] <= 5.0f) || !(wh[1] >= 0.01f && wh[1] <= 5.0f)))
      ok = a.fail("--panel: each side must be 0.01..5 m");
    rc.screen = render::centredPanel(wh[0], wh[1]);
  } else if (!std::strcmp(o, "--no-overlay")) rc.overlay = false;
  else if (!std::strcmp(o, "--no-box")) rc.hand_box = false;
  else if (!std::strcmp(o, "--no-points")) rc.points = false;
  else return 0;
  return ok ? 1 : -1;
}

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseRenderOptions(Args& a, RenderOptions& ro) {
  ro.rc.gpu_wait_ns = 1'000'000'000;  // headless: llvmpipe on a busy host may take longer than the kiosk's bound
  ro.common.accepts = CommonOptions::kFrames | CommonOptions::kQuiet;
  ro.common.frames = 620;
  ro.common.frames_max = 1'000'000;
  const int prc =
      parseOptions(a, ro.common, nullptr, kUsage, [&](const char* o) { return parseRenderOption(a, o, ro); });
  if (prc >= 0) return prc;
  if (ro.video != nullptr && ro.chroma == render::Chroma::C420 && ((ro.hc.width | ro.hc.height) & 1u))
    return a.fail("--chroma 420 needs an even width and height"), 2;
  return -1;
}

// What start-up makes: the EGL surface, the renderer's GL objects, the scene and every buffer.
struct RenderRig {
  drv::PosixClock clock;
  std::unique_ptr<render::HeadlessSurface> surface;
  std::unique_ptr<render::Renderer> renderer;
  std::unique_ptr<render::StandInScene> scene_gen;
  std::unique_ptr<rt::SceneSnapshot> scene;
  fw::io::ImageRgb8 img;
  std::size_t rgb_bytes = 0;
  render::Y4mWriter y4m;
};

// Returns -1 to go on, else the exit status (the reason reported through `a`).
int startRender(Args& a, const RenderOptions& ro, RenderRig& rig) {
  if (ro.png_dir != nullptr && mkdir(ro.png_dir, 0755) != 0 && errno != EEXIST)
    return a.fail("%s: cannot create: %s", ro.png_dir, std::strerror(errno)), 1;
  fw::ErrorText err;
  rig.surface = std::make_unique<render::HeadlessSurface>();
  if (rig.surface->open(ro.hc, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  rig.renderer = std::make_unique<render::Renderer>(rig.clock);
  if (rig.renderer->init(ro.rc, *rig.surface, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  rig.scene_gen = std::make_unique<render::StandInScene>();
  rig.scene = std::make_unique<rt::SceneSnapshot>();
  rig.rgb_bytes = std::size_t{ro.hc.width} * ro.hc.height * 3;
  rig.img.width = ro.hc.width;
  rig.img.height = ro.hc.height;
  rig.img.pixels = std::vector<uint8_t>(rig.rgb_bytes, 0);
  if (ro.video != nullptr &&
      rig.y4m.open(ro.video, ro.hc.width, ro.hc.height, 200, 9, ro.chroma, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), 1;
  return -1;
}

// The frame's outputs after its render: the readback (its time in `readback_ms`) into the video and the
// snapshots. False (the reason reported) when an output could not be written.
bool writeOutputs(Args& a, const RenderOptions& ro, RenderRig& rig, uint32_t i, uint32_t& snapshots,
                  double& readback_ms) {
  fw::ErrorText err;
  const int64_t t0 = rig.clock.nowNs();
  if (rig.surface->readRgb(rig.img.pixels.data(), rig.rgb_bytes, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), false;
  readback_ms = static_cast<double>(rig.clock.nowNs() - t0) / 1e6;
  if (ro.video != nullptr && rig.y4m.writeFrame(rig.img.pixels.data(), rig.rgb_bytes, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), false;
  if (ro.png_dir != nullptr && i % ro.png_every == 0) {
    char path[512];
    std::snprintf(path, sizeof path, "%s/frame_%05u.png", ro.png_dir, i);
    fw::ErrorText ioe;
    if (fw::io::writePng(path, rig.img, &ioe) != fw::Status::Ok) return a.fail("%s", ioe.text), false;
    ++snapshots;
  }
  return true;
}

// What the frames counted: their times, the snapshots written, the frames that failed to render.
struct RenderTally {
  RenderTimes times;
  uint32_t snapshots = 0, failures = 0;
};

// The scripted frames, rendered and (unless --quiet) written as JSON lines. Returns -1 to go on, else the
// exit status (an output that could not be written, reported).
int renderFrames(Args& a, const RenderOptions& ro, RenderRig& rig, Json& j, RenderTally& t) {
  const uint32_t frames = ro.common.frames;
  const bool readback = ro.readback();
  rt::SceneSnapshot& scene = *rig.scene;
  t.times.total.reserve(frames);
  t.times.submit.reserve(frames);
  for (uint32_t i = 0; i < frames; ++i) {
    rig.scene_gen->step(&scene);
    const rt::EyePositions eyes = render::scriptedEyes(i);
    render::FrameStats fs;
    const fw::Status rs = rig.renderer->render(scene, eyes, &fs);
    if (rs != fw::Status::Ok) {
      ++t.failures;
      std::fprintf(stderr, "backreach render: frame %u: %s (%u GL errors)\n", i, fw::statusName(rs), fs.gl_errors);
    }
    double readback_ms = 0;
    if (readback) {
      if (!writeOutputs(a, ro, rig, i, t.snapshots, readback_ms)) return 1;
      t.times.readback.push_back(readback_ms);
    }
    t.times.total.push_back(static_cast<double>(fs.total_ns) / 1e6);
    t.times.submit.push_back(static_cast<double>(fs.submit_ns) / 1e6);
    if (!ro.common.quiet) {
      const rt::EyePositions used = rig.renderer->lastEyes();
      j.beginObject().kv("frame", i).kv("render_ms", static_cast<double>(fs.total_ns) / 1e6);
      j.kv("submit_ms", static_cast<double>(fs.submit_ns) / 1e6);
      if (readback) j.kv("readback_ms", readback_ms);
      j.kv("draw_calls", fs.draw_calls).kv("gl_errors", fs.gl_errors).kv("hand", scene.hand != 0);
      j.kv("dice_fallen", scene.dice_fallen).kv("eye_left", used.left).kv("eye_right", used.right);
      j.endObject().line();
    }
  }
  return -1;
}

// The summary: one JSON line on stdout, one text line on stderr.
void reportRender(const RenderOptions& ro, const RenderRig& rig, const RenderTally& t, Json& j) {
  const render::HeadlessConfig& hc = ro.hc;
  const render::RenderCounters& c = rig.renderer->counters();
  const rt::SceneSnapshot& scene = *rig.scene;
  j.beginObject().beginObject("summary");
  j.kv("frames", ro.common.frames).kv("width", hc.width).kv("height", hc.height);
  j.kv("anaglyph", render::anaglyphName(ro.rc.anaglyph)).kv("renderer", rig.surface->rendererName());
  writeStats(j, "render_ms", t.times.total);
  writeStats(j, "submit_ms", t.times.submit);
  if (ro.readback()) writeStats(j, "readback_ms", t.times.readback);
  j.kv("gl_errors", c.gl_errors).kv("gpu_timeouts", c.gpu_timeouts).kv("bad_eyes", c.bad_eyes);
  j.kv("bad_items", c.bad_items).kv("dice_fallen", scene.dice_fallen).kv("dice", scene.die_count);
  if (ro.video != nullptr) j.kv("video", ro.video).kv("video_frames", rig.y4m.frames());
  if (ro.png_dir != nullptr) j.kv("png_dir", ro.png_dir).kv("snapshots", t.snapshots);
  j.endObject().endObject().line();
  std::fprintf(
      stderr, "backreach render: %u frames %ux%u (%s, %s): render median %.2f ms, p99 %.2f ms; %llu GL errors\n",
      ro.common.frames, hc.width, hc.height, render::anaglyphName(ro.rc.anaglyph), rig.surface->rendererName(),
      percentile(t.times.total, 0.5), percentile(t.times.total, 0.99), static_cast<unsigned long long>(c.gl_errors));
}

}  // namespace

int cmdRender(int argc, char** argv) {
  Args a("render", argc, argv);
  RenderOptions ro;
  if (const int prc = parseRenderOptions(a, ro); prc >= 0) return prc;
  // Start-up: the EGL context, the renderer's GL objects and every buffer.
  auto rig = std::make_unique<RenderRig>();
  if (const int src = startRender(a, ro, *rig); src >= 0) return src;
  Json j(stdout);
  RenderTally t;
  if (const int frc = renderFrames(a, ro, *rig, j, t); frc >= 0) return frc;
  fw::ErrorText err;
  if (ro.video != nullptr && rig->y4m.close(&err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  reportRender(ro, *rig, t, j);
  rig->renderer->shutdown();
  rig->surface->close();
  return t.failures == 0 ? 0 : 1;
}

}  // namespace cli
