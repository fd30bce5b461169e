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

struct RenderTimes {  // each frame's times in ms
  std::vector<double> total, submit, readback;
};

void writeStats(Json& j, const char* key, const std::vector<double>& v) {
  j.beginObject(key);
  j.kv("median", percentile(v, 0.5)).kv("p99", percentile(v, 0.99)).kv("max", percentile(v, 1.0));
  j.endObject();
}

}  // namespace

int cmdRender(int argc, char** argv) {
  Args a("render", argc, argv);
  uint32_t png_every = 60;
  render::HeadlessConfig hc;
  render::RenderConfig rc;
  rc.gpu_wait_ns = 1'000'000'000;  // headless: llvmpipe on a busy host may take longer than the kiosk's bound
  const char* video = nullptr;
  const char* png_dir = nullptr;
  render::Chroma chroma = render::Chroma::C420;
  CommonOptions common;
  common.accepts = CommonOptions::kFrames | CommonOptions::kQuiet;
  common.frames = 620;
  common.frames_max = 1'000'000;
  const int prc = parseOptions(a, common, nullptr, kUsage, [&](const char* o) {
    bool ok = true;
    const char* s = nullptr;
    if (!std::strcmp(o, "--size")) {
      ok = a.str(o, s);
      unsigned w = 0, h = 0;
      char tail = 0;
      if (ok && (std::sscanf(s, "%ux%u%c", &w, &h, &tail) != 2 || w < 16 || h < 16 || w > 4096 || h > 4096))
        ok = a.fail("--size: '%s' is not WxH with 16..4096 per side", s);
      hc.width = w;
      hc.height = h;
    } else if (!std::strcmp(o, "--video"))
      ok = a.str(o, video);
    else if (!std::strcmp(o, "--chroma")) {
      ok = a.str(o, s);
      if (ok && !std::strcmp(s, "420"))
        chroma = render::Chroma::C420;
      else if (ok && !std::strcmp(s, "444"))
        chroma = render::Chroma::C444;
      else if (ok)
        ok = a.fail("--chroma: '%s' is not 420 or 444", s);
    } else if (!std::strcmp(o, "--png"))
      ok = a.str(o, png_dir);
    else if (!std::strcmp(o, "--png-every"))
      ok = a.u32(o, png_every, 1, 1'000'000);
    else if (!std::strcmp(o, "--anaglyph")) {
      ok = a.str(o, s);
      if (!ok) {
      } else if (!std::strcmp(s, "mask"))
        rc.anaglyph = render::AnaglyphMode::ColourMask;
      else if (!std::strcmp(s, "dubois"))
        rc.anaglyph = render::AnaglyphMode::Dubois;
      else if (!std::strcmp(s, "left"))
        rc.anaglyph = render::AnaglyphMode::LeftOnly;
      else if (!std::strcmp(s, "right"))
        rc.anaglyph = render::AnaglyphMode::RightOnly;
      else
        ok = a.fail("--anaglyph: '%s' is not mask, dubois, left or right", s);
    } else if (!std::strcmp(o, "--eye-sep"))
      ok = a.f32(o, rc.eye_separation_m, 0.0f, 0.2f);
    else if (!std::strcmp(o, "--panel")) {
      float wh[2] = {0, 0};
      ok = a.floats(o, wh, 2);
      if (ok && (!(wh[0] >= 0.01f && wh[0] <= 5.0f) || !(wh[1] >= 0.01f && wh[1] <= 5.0f)))
        ok = a.fail("--panel: each side must be 0.01..5 m");
      rc.screen = render::centredPanel(wh[0], wh[1]);
    } else if (!std::strcmp(o, "--no-overlay"))
      rc.overlay = false;
    else if (!std::strcmp(o, "--no-box"))
      rc.hand_box = false;
    else if (!std::strcmp(o, "--no-points"))
      rc.points = false;
    else
      return 0;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  const uint32_t frames = common.frames;
  const bool quiet = common.quiet;
  if (video != nullptr && chroma == render::Chroma::C420 && ((hc.width | hc.height) & 1u))
    return a.fail("--chroma 420 needs an even width and height"), 2;
  if (png_dir != nullptr && mkdir(png_dir, 0755) != 0 && errno != EEXIST)
    return a.fail("%s: cannot create: %s", png_dir, std::strerror(errno)), 1;

  // Start-up: the EGL context, the renderer's GL objects and every buffer.
  fw::ErrorText err;
  auto surface = std::make_unique<render::HeadlessSurface>();
  if (surface->open(hc, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  drv::PosixClock clock;
  auto renderer = std::make_unique<render::Renderer>(clock);
  if (renderer->init(rc, *surface, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  auto scene_gen = std::make_unique<render::StandInScene>();
  auto scene = std::make_unique<rt::SceneSnapshot>();
  const std::size_t rgb_bytes = std::size_t{hc.width} * hc.height * 3;
  fw::io::ImageRgb8 img;
  img.width = hc.width;
  img.height = hc.height;
  img.pixels = std::vector<uint8_t>(rgb_bytes, 0);
  render::Y4mWriter y4m;
  if (video != nullptr && y4m.open(video, hc.width, hc.height, 200, 9, chroma, &err) != fw::Status::Ok)
    return a.fail("%s", err.text), 1;
  const bool readback = video != nullptr || png_dir != nullptr;

  Json j(stdout);
  RenderTimes sum;
  sum.total.reserve(frames);
  sum.submit.reserve(frames);
  uint32_t snapshots = 0, failures = 0;
  for (uint32_t i = 0; i < frames; ++i) {
    scene_gen->step(scene.get());
    const rt::EyePositions eyes = render::scriptedEyes(i);
    render::FrameStats fs;
    const fw::Status rs = renderer->render(*scene, eyes, &fs);
    if (rs != fw::Status::Ok) {
      ++failures;
      std::fprintf(stderr, "backreach render: frame %u: %s (%u GL errors)\n", i, fw::statusName(rs), fs.gl_errors);
    }
    double readback_ms = 0;
    if (readback) {
      const int64_t t0 = clock.nowNs();
      if (surface->readRgb(img.pixels.data(), rgb_bytes, &err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
      readback_ms = static_cast<double>(clock.nowNs() - t0) / 1e6;
      sum.readback.push_back(readback_ms);
      if (video != nullptr && y4m.writeFrame(img.pixels.data(), rgb_bytes, &err) != fw::Status::Ok)
        return a.fail("%s", err.text), 1;
      if (png_dir != nullptr && i % png_every == 0) {
        char path[512];
        std::snprintf(path, sizeof path, "%s/frame_%05u.png", png_dir, i);
        fw::ErrorText ioe;
        if (fw::io::writePng(path, img, &ioe) != fw::Status::Ok) return a.fail("%s", ioe.text), 1;
        ++snapshots;
      }
    }
    sum.total.push_back(static_cast<double>(fs.total_ns) / 1e6);
    sum.submit.push_back(static_cast<double>(fs.submit_ns) / 1e6);
    if (!quiet) {
      const rt::EyePositions used = renderer->lastEyes();
      j.beginObject().kv("frame", i).kv("render_ms", static_cast<double>(fs.total_ns) / 1e6);
      j.kv("submit_ms", static_cast<double>(fs.submit_ns) / 1e6);
      if (readback) j.kv("readback_ms", readback_ms);
      j.kv("draw_calls", fs.draw_calls).kv("gl_errors", fs.gl_errors).kv("hand", scene->hand != 0);
      j.kv("dice_fallen", scene->dice_fallen).kv("eye_left", used.left).kv("eye_right", used.right);
      j.endObject().line();
    }
  }
  if (video != nullptr && y4m.close(&err) != fw::Status::Ok) return a.fail("%s", err.text), 1;
  const render::RenderCounters& c = renderer->counters();
  j.beginObject().beginObject("summary");
  j.kv("frames", frames).kv("width", hc.width).kv("height", hc.height);
  j.kv("anaglyph", render::anaglyphName(rc.anaglyph)).kv("renderer", surface->rendererName());
  writeStats(j, "render_ms", sum.total);
  writeStats(j, "submit_ms", sum.submit);
  if (readback) writeStats(j, "readback_ms", sum.readback);
  j.kv("gl_errors", c.gl_errors).kv("gpu_timeouts", c.gpu_timeouts).kv("bad_eyes", c.bad_eyes);
  j.kv("bad_items", c.bad_items).kv("dice_fallen", scene->dice_fallen).kv("dice", scene->die_count);
  if (video != nullptr) j.kv("video", video).kv("video_frames", y4m.frames());
  if (png_dir != nullptr) j.kv("png_dir", png_dir).kv("snapshots", snapshots);
  j.endObject().endObject().line();
  std::fprintf(stderr, "backreach render: %u frames %ux%u (%s, %s): render median %.2f ms, p99 %.2f ms; %llu GL errors\n",
               frames, hc.width, hc.height, render::anaglyphName(rc.anaglyph), surface->rendererName(),
               percentile(sum.total, 0.5), percentile(sum.total, 0.99), static_cast<unsigned long long>(c.gl_errors));
  renderer->shutdown();
  surface->close();
  return failures == 0 ? 0 : 1;
}

}  // namespace cli
