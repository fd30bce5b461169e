// The renderer's frame path makes no heap allocation in this code, counted; Mesa's own allocations inside
// GL calls are measured and printed (render/README.md records the figures). The counters are
// tests/alloc_counter's split form (test_alloc_counter_own): our code's calls apart from the process's.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>
#include <vector>

#include "drivers/posix/posix_clock.hpp"
#include "render/egl_headless.hpp"
#include "render/renderer.hpp"
#include "render/standin.hpp"
#include "render/y4m_writer.hpp"
#include "tests/render/render_test_util.hpp"

#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

TEST(RenderAlloc, CountersSeeOursAndTheLibrariesApart) {
  alloc_counter::arm();
  // Each allocation is pinned inside the counted window by an empty asm that takes its result: the compiler
  // may otherwise elide a malloc/free pair, or move a call it knows touches no other memory (clang does so
  // with strdup) past the store that disarms the counter.
  void* a = std::malloc(32);  // ours (this executable) and all
  asm volatile("" : : "g"(a) : "memory");
  char* b = strdup("inside libc");  // libc's own malloc: all only
  asm volatile("" : : "g"(b) : "memory");
  int* c = new int(5);  // ours
  asm volatile("" : : "g"(c) : "memory");
  alloc_counter::disarm();
  std::free(a);
  std::free(b);
  delete c;
  EXPECT_EQ(alloc_counter::ownCount(), 2u);
  EXPECT_EQ(alloc_counter::count(), 3u);
}

TEST(RenderAlloc, FramePathMakesNoHeapAllocationInOurCode) {
  // The kiosk's panel size and four seconds of frames; under user-mode emulation (qemu) a smaller image
  // and fewer frames keep the run to about a minute (the code path is the same).
  const bool emulated = rtest::underUserEmulation();
  const uint32_t kW = emulated ? 200 : 800, kH = emulated ? 120 : 480;
  const uint32_t kFrames = emulated ? 24 : 120;
  if (emulated) std::printf("note: under user-mode emulation: %ux%u, %u frames\n", kW, kH, kFrames);
  auto surface = std::make_unique<render::HeadlessSurface>();
  render::HeadlessConfig hc;
  hc.width = kW;
  hc.height = kH;
  fw::ErrorText err;
  const fw::Status os = surface->open(hc, &err);
  if (os == fw::Status::Unsupported) GTEST_SKIP() << "SKIPPED: no surfaceless Mesa EGL here: " << err.text;
  ASSERT_EQ(os, fw::Status::Ok) << err.text;
  drv::PosixClock clock;
  auto r = std::make_unique<render::Renderer>(clock);
  auto gen = std::make_unique<render::StandInScene>();
  auto scene = std::make_unique<rt::SceneSnapshot>();
  std::vector<uint8_t> rgb(std::size_t{kW} * kH * 3);
  char path[] = "/tmp/render_alloc_XXXXXX";
  ASSERT_NE(mkdtemp(path), nullptr);
  const std::string video = std::string(path) + "/run.y4m";
  render::RenderConfig rc;
  rc.gpu_wait_ns = 1'000'000'000;  // a loaded host's llvmpipe may need longer than the kiosk's bound
  ASSERT_EQ(r->init(rc, *surface, &err), fw::Status::Ok) << err.text;
  render::Y4mWriter y4m;
  ASSERT_EQ(y4m.open(video.c_str(), kW, kH, 200, 9, render::Chroma::C420, &err), fw::Status::Ok) << err.text;
  const render::AnaglyphMode modes[] = {render::AnaglyphMode::ColourMask, render::AnaglyphMode::Dubois};
  uint32_t failures = 0;
  // Library allocations (count, bytes) per part of the frame: render (colour mask), render (Dubois),
  // readback, Y4M conversion and write.
  uint64_t part_n[4] = {}, part_bytes[4] = {};
  auto account = [&](int part, uint64_t n0, uint64_t b0) {
    part_n[part] += alloc_counter::count() - n0;
    part_bytes[part] += alloc_counter::bytesAllocated() - b0;
  };
  auto frame = [&](uint32_t f, render::AnaglyphMode m) {
    gen->step(scene.get());
    r->setMode(m);
    render::FrameStats fs;
    uint64_t n0 = alloc_counter::count(), b0 = alloc_counter::bytesAllocated();
    const fw::Status rs = r->render(*scene, render::scriptedEyes(f), &fs);
    account(m == render::AnaglyphMode::ColourMask ? 0 : 1, n0, b0);
    if (rs != fw::Status::Ok) (void)err.set(rs, "frame %u: render: %s", f, fw::statusName(rs));
    failures += rs != fw::Status::Ok;
    n0 = alloc_counter::count(), b0 = alloc_counter::bytesAllocated();
    failures += surface->readRgb(rgb.data(), rgb.size(), &err) != fw::Status::Ok;
    account(2, n0, b0);
    n0 = alloc_counter::count(), b0 = alloc_counter::bytesAllocated();
    failures += y4m.writeFrame(rgb.data(), rgb.size(), &err) != fw::Status::Ok;
    account(3, n0, b0);
  };
  // Warm-up: both modes, overlay on and off, with and without the hand (lines and points), because
  // llvmpipe compiles a shader variant (LLVM, heap) the first time each state combination is drawn.
  {
    auto warm_gen = std::make_unique<render::StandInScene>();
    auto warm = std::make_unique<rt::SceneSnapshot>();
    for (uint32_t f = 0; f <= 250; ++f) warm_gen->step(warm.get());
    render::FrameStats fs;
    for (uint32_t k = 0; k < 8; ++k) {
      r->setOverlay(k % 2 == 0);
      r->setMode(modes[(k / 2) % 2]);
      failures += r->render(*warm, render::scriptedEyes(250), &fs) != fw::Status::Ok;
    }
  }
  for (uint32_t f = 0; f < 16; ++f) {
    r->setOverlay(f % 2 == 0);
    frame(f, modes[(f / 2) % 2]);
  }
  r->setOverlay(true);
  for (int k = 0; k < 4; ++k) part_n[k] = part_bytes[k] = 0;
  uint64_t ours = 0, all = 0, bytes = 0;
  const void* first_caller = nullptr;
  const uint32_t first = emulated ? 100 : 16;  // the hand's entry into the wall is at frames 100..
  for (uint32_t f = 16; f < first; ++f) gen->step(scene.get());
  for (uint32_t f = first; f < first + kFrames; ++f) {
    alloc_counter::arm();
    frame(f, modes[f % 2]);
    alloc_counter::disarm();
    if (alloc_counter::ownCount() > 0 && first_caller == nullptr) first_caller = alloc_counter::ownCaller(0);
    ours += alloc_counter::ownCount();
    all += alloc_counter::count();
    bytes += alloc_counter::bytesAllocated();
  }
  ASSERT_EQ(failures, 0u) << err.text;
  EXPECT_EQ(ours, 0u) << "the renderer, readback and video writer allocated in the frame path; first caller "
                      << "at offset 0x" << std::hex
                      << (static_cast<const char*>(first_caller) -
                          static_cast<const char*>(alloc_counter::executableStart()))
                      << " (addr2line -f -C -e test_render_alloc OFFSET)";
  std::printf(
      "measured: over %u frames at %ux%u (colour-mask and Dubois alternating, overlay on, readback, Y4M): "
      "our code %llu allocations; the process in total (Mesa/llvmpipe inside GL calls) %llu allocations, "
      "%.1f per frame, %llu bytes\n",
      kFrames, kW, kH, static_cast<unsigned long long>(ours), static_cast<unsigned long long>(all),
      static_cast<double>(all) / kFrames, static_cast<unsigned long long>(bytes));
  const char* parts[4] = {"render colour-mask", "render Dubois", "readback", "Y4M"};
  for (int k = 0; k < 4; ++k) {
    const double frames_in_part = k < 2 ? kFrames / 2.0 : static_cast<double>(kFrames);
    std::printf("measured:   %-18s %7.1f allocations/frame, %10.0f bytes/frame\n", parts[k],
                static_cast<double>(part_n[k]) / frames_in_part, static_cast<double>(part_bytes[k]) / frames_in_part);
  }
  RecordProperty("library_allocations_per_frame", std::to_string(static_cast<double>(all) / kFrames));
  EXPECT_EQ(y4m.close(&err), fw::Status::Ok);
  r->shutdown();
  surface->close();
  std::remove(video.c_str());
  rmdir(path);
}

}  // namespace
