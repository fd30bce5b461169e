// The start-up calibration's targets on the board's display: `backreach run --board sim` with
// `[calibration] on_start` and `--snapshots DIR` (the headless display, read back) renders the calibration
// scene through the board's renderer and writes it at each target shown. From one snapshot to the next the
// pixels that change must lie where the viewer sees the target just taken (large -> small) and the next one
// (tiny -> large), as test_calib_render measures for the calibrate command; the last one says the
// calibration is done, and the game runs after it. Skipped without a surfaceless Mesa EGL.
#include <gtest/gtest.h>
#include <spng.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "firmware/calib/calibration.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/config/config_file.hpp"
#include "firmware/config/last_good.hpp"
#include "render/egl_headless.hpp"
#include "tests/firmware/cli/cli_capture.hpp"

namespace {

struct Rgb {
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> px;
};

bool readRgb(const std::string& path, Rgb& out) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  spng_ctx* ctx = spng_ctx_new(0);
  spng_set_png_file(ctx, f);
  spng_ihdr ihdr{};
  size_t size = 0;
  bool ok = spng_get_ihdr(ctx, &ihdr) == 0 && spng_decoded_image_size(ctx, SPNG_FMT_RGB8, &size) == 0;
  if (ok) {
    out.width = ihdr.width;
    out.height = ihdr.height;
    out.px.resize(size);
    ok = spng_decode_image(ctx, out.px.data(), size, SPNG_FMT_RGB8, 0) == 0;
  }
  spng_ctx_free(ctx);
  std::fclose(f);
  return ok && out.px.size() == size_t{out.width} * out.height * 3;
}

bool eglAvailable(std::string& why) {
  render::HeadlessConfig hc;
  hc.width = hc.height = 16;
  fw::ErrorText err;
  auto s = std::make_unique<render::HeadlessSurface>();
  const bool ok = s->open(hc, &err) == fw::Status::Ok;
  if (!ok) why = err.text;
  s->close();
  return ok;
}

TEST(StartCalibrationDisplay, TheTargetsAreShownOnTheBoardsDisplayAndTheGameStartsAfter) {
  std::string why;
  if (!eglAvailable(why)) GTEST_SKIP() << "skipped: no surfaceless Mesa EGL here: " << why;
  char dir[] = "/tmp/backreach_startcal_disp_XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string d = dir, conf = d + "/kiosk.toml", out = d + "/calibrated.toml", snaps = d + "/snaps";
  // The simulated board's start-up test (start_calibration_test.sh): 8 targets, 2 x 2 at 0.25 and 0.35 m.
  {
    FILE* f = std::fopen(conf.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(
        f,
        "[camera.pose]\nposition_m = [0.02, 0.26, 0.02]\nrotation_deg = [58.0, 2.0, -1.5]\n"
        "[pipeline]\nbackground_frames = 10\n"
        "[calibration]\non_start = true\noutput = \"%s\"\ncolumns = 2\nrows = 2\ndepth_near_m = 0.25\n"
        "depth_far_m = 0.35\nwidth_m = 0.2\nheight_m = 0.14\nhold_s = 0.3\nstrays = 1\nfinger_radius_mm = 9.5\n",
        out.c_str());
    std::fclose(f);
  }
  std::vector<std::string> lines;
  const int rc = clitest::captureStdout(
      cli::cmdRun,
      {"--board", "sim", "--unpaced", "--frames", "2", "--no-journal", "--no-log", "--rt-priority", "0", "--no-mlock",
       "--quiet", "--no-physics", "--config", conf, "--state-dir", d, "--snapshots", snaps},
      lines);
  ASSERT_EQ(rc, 0);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines.back().find("\"frames\":2,"), std::string::npos) << "the game after it: " << lines.back();
  EXPECT_EQ(access(out.c_str(), F_OK), 0) << "the calibrated file";

  auto cfg = std::make_unique<fw::config::LoadedConfig>();
  fw::ErrorText err;
  ASSERT_EQ(fw::config::loadConfig(conf.c_str(), *cfg, &err, 1, nullptr), fw::Status::Ok) << err.text;
  fw::calib::LayoutParams lp;
  lp.columns = lp.rows = 2;
  lp.width_m = 0.2f;
  lp.height_m = 0.14f;
  lp.depth_guide = true;
  lp.depth_near_m = 0.25f;
  lp.depth_far_m = 0.35f;
  hal::Vec3 t[fw::calib::kMaxTargets];
  const uint32_t n = fw::calib::layoutTargets(lp, t);
  ASSERT_EQ(n, 8u);
  const float pw = cfg->board.display_width_m, ph = cfg->board.display_height_m;

  std::vector<Rgb> shots(n);
  for (uint32_t k = 0; k < n; ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "/calibration_target_%02u.png", k + 1);
    ASSERT_TRUE(readRgb(snaps + name, shots[k])) << snaps + name << ": no snapshot of target " << k + 1;
  }
  Rgb done;
  EXPECT_TRUE(readRgb(snaps + "/calibration_done_08.png", done)) << "no snapshot at the end";
  // Where target i appears on the panel from the default eyes (midpoint (0, 0, -0.6)), in pixels.
  const uint32_t W = shots[0].width, H = shots[0].height;
  const float px_per_m = float(W) / pw;
  auto at = [&](uint32_t i, float& u, float& v) {
    const float s = 0.6f / (0.6f + t[i].z);
    u = (t[i].x * s / pw + 0.5f) * float(W);
    v = (0.5f - t[i].y * s / ph) * float(H);
  };
  for (uint32_t k = 0; k + 1 < n; ++k) {
    const Rgb& a = shots[k];
    const Rgb& b = shots[k + 1];
    ASSERT_EQ(a.width, W);
    ASSERT_EQ(b.height, H);
    float u[2], v[2];
    at(k, u[0], v[0]);
    at(k + 1, u[1], v[1]);
    double su[2] = {0, 0}, sv[2] = {0, 0};
    uint32_t count[2] = {0, 0}, far = 0;
    // 30 mm about each target: the die and its two eyes' images (the notice line and the hand's spheres, drawn
    // where the fingertip was, change too: left out).
    const float r = 0.03f * px_per_m;
    for (uint32_t y = 0; y < H; ++y)
      for (uint32_t x = 0; x < W; ++x) {
        const size_t i = (size_t{y} * W + x) * 3;
        if (std::abs(int(a.px[i]) - int(b.px[i])) + std::abs(int(a.px[i + 1]) - int(b.px[i + 1])) +
                std::abs(int(a.px[i + 2]) - int(b.px[i + 2])) <=
            30)
          continue;
        const float d0 = std::hypot(float(x) - u[0], float(y) - v[0]),
                    d1 = std::hypot(float(x) - u[1], float(y) - v[1]);
        const int j = d0 <= d1 ? 0 : 1;
        if (std::fmin(d0, d1) > r) {
          ++far;
          continue;
        }
        su[j] += x, sv[j] += y, ++count[j];
      }
    for (int j = 0; j < 2; ++j) {
      ASSERT_GT(count[j], 50u) << "target " << k + 1 + j << " does not change where it is seen (snapshots " << k + 1
                               << " -> " << k + 2 << ")";
      EXPECT_NEAR(su[j] / count[j], u[j], 0.015f * px_per_m) << "target " << k + 1 + j;
      EXPECT_NEAR(sv[j] / count[j], v[j], 0.015f * px_per_m) << "target " << k + 1 + j;
    }
    std::printf("snapshots %u -> %u: %u and %u pixels changed at the two targets, %u elsewhere (the notice)\n", k + 1,
                k + 2, count[0], count[1], far);
  }

  // Clean up (the snapshot folder holds the game's snapshots too).
  for (const char* sub : {"/snaps", ""}) {
    const std::string p = d + sub;
    std::string cmd = "find '" + p + "' -maxdepth 1 -type f -delete";
    if (std::system(cmd.c_str()) != 0) std::printf("could not clean %s\n", p.c_str());
  }
  rmdir(snaps.c_str());
  rmdir(dir);
}

}  // namespace
