// backreach record: the simulated ToF camera through the live pipeline while the recorder writes every
// frame, as the firmware's I/O side feeds it; optionally the black box as well, dumping the frames around
// each tracking loss or overrun. Prints a summary line with the live run's result hash, which
// `backreach replay` of the recording reproduces.
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>
#include <thread>

#include "drivers/posix/posix_clock.hpp"
#include "drivers/sim/sim_tof_camera.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/pacing.hpp"
#include "firmware/cli/report.hpp"
#include "firmware/record/black_box.hpp"
#include "firmware/record/recorder.hpp"
#include "firmware/record/replay.hpp"
#include "rt_pipeline/pipeline.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach record --out FILE [options]\n"
    "  --out FILE       the recording (FORMAT.md in firmware/record)\n"
    "  --frames N       frames to record (default 620: one loop of the hand script)\n"
    "  --seed S         noise seed of the simulated camera (default 1)\n"
    "  --paced          one frame every 45 ms, fed like the firmware (a full ring drops and counts);\n"
    "                   unpaced (default) the tool waits for the writer instead, so nothing is dropped\n"
    "  --level L        zstd level 0..9 (default 1; 0 stores frames raw)\n"
    "  --slots N        frame ring slots (default 8)\n"
    "  --max-mb M       size cap per file in MiB (default 1024)\n"
    "  --rotate K       at the cap, continue in FILE.1 .. FILE.K-1 (default: stop at the cap)\n"
    "  --black-box DIR  also keep the last seconds in memory; dump them to DIR/blackbox-NNN.brec when\n"
    "                   tracking is lost or a frame's detection takes longer than --miss-ms\n"
    "  --bb-seconds S   history kept before a trigger (default 4)\n"
    "  --bb-post N      frames kept after a trigger (default 22)\n"
    "  --miss-ms MS     detection time counted as a deadline miss (default 45)\n";

}  // namespace

namespace {

// The command's own options (the frame count, seed and pacing are the common ones).
struct RecordOptions {
  CommonOptions common;
  uint32_t level = 1, slots = 8, max_mb = 1024, rotate = 0, bb_post = 22;
  float bb_seconds = 4.0f, miss_ms = 45.0f;
  const char* out = nullptr;
  const char* bb_dir = nullptr;
};

// -1 when the recording may start, else the exit status (0 after --help, 2 on a usage error).
int parseRecordOptions(Args& a, RecordOptions& o, rt::PipelineParams& p) {
  o.common.accepts = CommonOptions::kFrames | CommonOptions::kSeed | CommonOptions::kPaced;
  o.common.frames = drv::sim::SimTofCamera::kLoopFrames;
  const int prc = parseOptions(a, o.common, &p, kUsage, [&](const char* opt) {
    bool ok = true;
    if (!std::strcmp(opt, "--out")) ok = a.str(opt, o.out);
    else if (!std::strcmp(opt, "--level")) ok = a.u32(opt, o.level, 0, 9);
    else if (!std::strcmp(opt, "--slots")) ok = a.u32(opt, o.slots, 1, 256);
    else if (!std::strcmp(opt, "--max-mb")) ok = a.u32(opt, o.max_mb, 2, 1'000'000);
    else if (!std::strcmp(opt, "--rotate")) ok = a.u32(opt, o.rotate, 2, 1000);
    else if (!std::strcmp(opt, "--black-box")) ok = a.str(opt, o.bb_dir);
    else if (!std::strcmp(opt, "--bb-seconds")) ok = a.f32(opt, o.bb_seconds, 0.1f, 600.0f);
    else if (!std::strcmp(opt, "--bb-post")) ok = a.u32(opt, o.bb_post, 0, 100'000);
    else if (!std::strcmp(opt, "--miss-ms")) ok = a.f32(opt, o.miss_ms, 0.0f, 10'000.0f);
    else return 0;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  if (!o.out) return a.fail("--out FILE is required (see backreach record --help)"), 2;
  return -1;
}

// The recorder and, with --black-box, the black box, started on the camera's stream. false: reported.
bool startWriters(const RecordOptions& o, const hal::TofDeviceInfo& info, const rt::PipelineParams& p,
                  std::unique_ptr<fw::rec::Recorder>& rec, std::unique_ptr<fw::rec::BlackBox>& bb) {
  fw::rec::RecorderConfig rc;
  rc.slots = o.slots;
  rc.level = int(o.level);
  rc.max_bytes = uint64_t{o.max_mb} << 20;
  if (o.rotate) rc.on_cap = fw::rec::CapPolicy::Rotate, rc.max_files = o.rotate;
  rec = std::make_unique<fw::rec::Recorder>(rc);
  fw::ErrorText err;
  if (rec->start(o.out, info, p, &err) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach record: %s\n", err.text);
    return false;
  }
  if (!o.bb_dir) return true;
  fw::rec::BlackBoxConfig bc;
  bc.slots = o.slots;
  bc.seconds = o.bb_seconds;
  bc.post_frames = o.bb_post;
  bc.prefix_frames = p.background ? p.background_frames : 0;
  bc.level = int(o.level);
  bb = std::make_unique<fw::rec::BlackBox>(bc);
  if (bb->start(o.bb_dir, info, p, &err) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach record: %s\n", err.text);
    return false;
  }
  return true;
}

// What the frames of a recording came to.
struct RecordTally {
  rt::ResultHash hash;
  uint32_t hands = 0, lost = 0, misses = 0, waits = 0, camera_misses = 0;
};

// The views of the summary's tables: its JSON object and its text line.
constexpr uint8_t R = Counters::kRunJson, T = Counters::kText;

// The summary: one JSON line on stdout, one text line on stderr, from one list of tables.
void writeRecordSummary(const RecordOptions& o, const RecordTally& t, const fw::rec::RecorderCounters& k,
                        const fw::rec::BlackBox* bb, double wall_s) {
  char hx[24];
  std::snprintf(hx, sizeof hx, "%016" PRIx64, t.hash.value());
  Summary sum;
  SummaryPart& p = sum.add();
  std::snprintf(p.lead, sizeof p.lead, "record: ");
  p.rows.s(R, "file", nullptr, o.out)
      .u(R, "frames", nullptr, o.common.frames)
      .u(R, "frames_with_hand", nullptr, t.hands)
      .u(R | T, "frames_written", "%llu frames", k.frames_written, "")
      .u(R | T, "bytes", "%llu bytes", k.bytes_written)
      .f(R | T, "bytes_per_frame", "(%.0f per frame",
         k.frames_written ? double(k.bytes_written) / double(k.frames_written) : 0.0, " ")
      .f(R | T, "compression_ratio", "%.1f%% of raw)",
         k.raw_bytes ? double(k.bytes_written) / double(k.raw_bytes) : 0.0, Counters::kPercent)
      .s(R | T, "result_hash", "result hash %s", hx)
      .u(R, "frames_dropped", nullptr, k.frames_dropped)
      .u(R, "frames_refused", nullptr, k.frames_refused)
      .u(R, "files", nullptr, k.files)
      .b(R, "capped", k.capped)
      .u(R, "writer_waits", nullptr, t.waits);
  if (bb) {
    const fw::rec::BlackBoxCounters b = bb->counters();
    SummaryPart& m = sum.add(SummaryPart::kObject, "black_box");
    m.text = false;
    m.rows.u(R, "triggers", nullptr, b.triggers)
        .u(R, "tracking_lost", nullptr, t.lost)
        .u(R, "deadline_misses", nullptr, t.misses)
        .u(R, "coalesced", nullptr, b.coalesced)
        .u(R, "refused", nullptr, b.refused)
        .u(R, "dumps", nullptr, b.dumps)
        .u(R, "dump_failures", nullptr, b.dump_failures)
        .u(R, "frames_dropped", nullptr, b.frames_dropped);
  }
  SummaryPart& w = sum.add();
  w.text = false;
  w.rows.f(R, "wall_s", nullptr, wall_s);
  Json j(stdout);
  j.beginObject();
  j.beginObject("summary");
  sum.writeJson(j);
  j.endObject();
  j.endObject();
  j.line();
  sum.writeText(stderr);
}

// The black box's triggers on frame `r`: tracking lost (on the frame it is lost), else a detection slower
// than --miss-ms.
void triggerBlackBox(fw::rec::BlackBox& bb, const RecordOptions& o, const rt::FrameResult& r, rt::TrackState prev,
                     RecordTally& t) {
  int64_t total_ns = 0;
  for (int64_t ns : r.stage_ns) total_ns += ns;
  if (r.state == rt::TrackState::Lost && prev != rt::TrackState::Lost) {
    ++t.lost;
    (void)bb.trigger(fw::rec::MarkReason::TrackingLost, r.seq, r.t_capture_ns);
  } else if (double(total_ns) * 1e-6 > double(o.miss_ms)) {
    ++t.misses;
    (void)bb.trigger(fw::rec::MarkReason::DeadlineMiss, r.seq, r.t_capture_ns);
  }
}

// The recorder and the black box stopped (their files closed); false, the reasons on stderr, when either
// failed.
bool stopWriters(fw::rec::Recorder& rec, fw::rec::BlackBox* bb) {
  fw::ErrorText err;
  const fw::Status rs = rec.stop(&err);
  if (rs != fw::Status::Ok) std::fprintf(stderr, "backreach record: %s\n", err.text);
  fw::ErrorText berr;
  const fw::Status bs = bb ? bb->stop(&berr) : fw::Status::Ok;
  if (bs != fw::Status::Ok) std::fprintf(stderr, "backreach record: black box: %s\n", berr.text);
  return rs == fw::Status::Ok && bs == fw::Status::Ok;
}

}  // namespace

int cmdRecord(int argc, char** argv) {
  Args a("record", argc, argv);
  rt::PipelineParams p;
  p.amplitude_min = drv::sim::kRecommendedAmplitudeThreshold;
  RecordOptions o;
  if (const int prc = parseRecordOptions(a, o, p); prc >= 0) return prc;
  const uint32_t frames = o.common.frames;
  const bool paced = o.common.paced;
  const uint32_t slots = o.slots;

  FramePacer pacer(paced);
  drv::PosixClock& wall = pacer.wall();
  hal::Clock& cam_clock = pacer.cameraClock();
  // Start-up: every large buffer is reserved here, before the first frame.
  SimRig rig;
  if (const int rc = rig.start(a, o.common.seed, pacer, p)) return rc;
  drv::sim::SimTofCamera* cam = rig.cam.get();
  hal::TofFrame* frame = rig.frame.get();
  rt::Pipeline* pipeline = rig.pipeline.get();
  std::unique_ptr<fw::rec::Recorder> rec;
  std::unique_ptr<fw::rec::BlackBox> bb;
  if (!startWriters(o, cam->info(), p, rec, bb)) return 1;
  if (cam->startStream() != fw::Status::Ok) return a.fail("simulated camera failed to start"), 1;

  RecordTally t;
  rt::TrackState prev = rt::TrackState::NoHand;
  const int64_t t_start = wall.nowNs();
  auto feed = [&](auto& sink, const hal::TofFrameView& v, int64_t ts) {
    // Unpaced, the tool is not an RT thread: it waits for a free slot so that the recording is complete.
    // Paced, it feeds like the firmware's I/O side: a full ring drops the frame (counted).
    while (!paced && sink.queued() >= slots) {
      ++t.waits;
      std::this_thread::sleep_for(std::chrono::microseconds(500));
    }
    (void)sink.push(v, ts);
  };
  for (uint32_t i = 0; i < frames; ++i) {
    const fw::Status s = pacer.next(i, *cam, *frame);
    if (s != fw::Status::Ok) {
      std::fprintf(stderr, "backreach record: frame %u: camera: %s\n", i, fw::statusName(s));
      ++t.camera_misses;
      continue;
    }
    // The I/O side's hand-off: the recorder (and black box) get the frame before the pipeline does.
    const int64_t t_rx = cam_clock.nowNs();
    feed(*rec, frame->view(), t_rx);
    if (bb) feed(*bb, frame->view(), t_rx);
    rt::FrameResult r;
    if (pipeline->processFrame(frame->view(), r) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach record: frame %u: pipeline rejected the frame\n", i);
      return 1;
    }
    t.hash.add(r);
    t.hands += r.hand;
    if (bb) triggerBlackBox(*bb, o, r, prev, t);
    prev = r.state;
    if ((i + 1) % 100 == 0 || i + 1 == frames)
      std::fprintf(stderr, "\rbackreach record: frame %u/%u, %" PRIu64 " bytes   ", i + 1, frames,
                   rec->counters().bytes_written);
  }
  std::fputc('\n', stderr);
  const bool stopped = stopWriters(*rec, bb.get());
  writeRecordSummary(o, t, rec->counters(), bb.get(), double(wall.nowNs() - t_start) * 1e-9);
  if (t.camera_misses) {
    std::fprintf(stderr, "backreach record: %u of %u frames not delivered by the camera: the recording lacks them\n",
                 t.camera_misses, frames);
    return 1;
  }
  return stopped ? 0 : 1;
}

}  // namespace cli
