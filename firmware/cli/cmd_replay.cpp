// backreach replay: a recording through the detection pipeline with its recorded configuration, unpaced
// (default) or at the recorded pace. One JSON line per frame (the shape of `backreach sim`), one per face
// observation and trigger mark, and a summary line with the bit-level hash of every frame's results. A
// damaged or truncated recording: its valid prefix is replayed, the summary names the error, exit 1.
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>

#include "drivers/posix/posix_clock.hpp"
#include "firmware/base/build_info.hpp"
#include "firmware/cli/commands.hpp"
#include "firmware/cli/json.hpp"
#include "firmware/cli/options.hpp"
#include "firmware/cli/pacing.hpp"
#include "firmware/cli/report.hpp"
#include "firmware/record/replay.hpp"

namespace cli {
namespace {

const char* const kUsage =
    "usage: backreach replay FILE [options]\n"
    "  --paced      sleep between frames to keep the recorded capture times (default: as fast as possible)\n"
    "  --quiet      no per-frame lines, only the summary\n"
    "  --no-physics do not step the wall of dice with the replayed hand\n"
    "  --no-timing  leave the per-stage timings out, so that two runs' outputs compare byte for byte\n"
    "  --accept-build-mismatch  replay a recording made with other floating-point rules anyway\n"
    "The recording's build (firmware version, architecture, floating-point rules, configuration hash) is\n"
    "compared with this one's: differences are reported on stderr and in the summary's \"build\" object.\n"
    "Exit status: 0 replayed to the end chunk; 1 damaged or truncated (the valid prefix was replayed);\n"
    "3 refused: recorded with other floating-point rules (the replay would not show what the kiosk did).\n";

// The views of the summary's tables: its JSON object and its text lines.
constexpr uint8_t R = Counters::kRunJson, T = Counters::kText;

// "build": the recording's build and this one's, and what differs (the notes).
void writeBuild(Json& j, const fw::rec::RecordingReader& rd, const fw::rec::BuildCheck& build) {
  j.beginObject("build");
  if (rd.hasBuild()) {
    char ch[24];
    std::snprintf(ch, sizeof ch, "%016" PRIx64, rd.build().config_hash);
    j.beginObject("recorded").kv("firmware", rd.build().firmware_version).kv("arch", rd.build().arch);
    j.kv("fp_rules", rd.build().fp_rules).kv("config_hash", ch).endObject();
  }
  j.beginObject("replay").kv("firmware", fw::buildInfo().firmware_version).kv("arch", fw::buildInfo().arch);
  j.kv("fp_rules", fw::buildInfo().fp_rules).endObject();
  j.beginArray("notes");
  for (uint32_t i = 0; i < build.count; ++i)
    j.beginObject()
        .kv("level", fw::rec::buildNoteLevelName(build.notes[i].level))
        .kv("what", build.notes[i].what)
        .kv("text", build.notes[i].text)
        .endObject();
  j.endArray();
  j.endObject();
}

}  // namespace

int cmdReplay(int argc, char** argv) {
  Args a("replay", argc, argv);
  const char* path = nullptr;
  CommonOptions opt;
  opt.accepts = CommonOptions::kPaced | CommonOptions::kQuiet;
  bool timing = true, physics = true, accept_mismatch = false;
  const int prc = parseOptions(a, opt, nullptr, kUsage, [&](const char* o) {
    bool ok = true;
    if (!std::strcmp(o, "--no-timing")) timing = false;
    else if (!std::strcmp(o, "--no-physics")) physics = false;
    else if (!std::strcmp(o, "--accept-build-mismatch")) accept_mismatch = true;
    else if (o[0] == '-' && o[1] != 0) return 0;
    else if (path) ok = a.fail("one recording at a time ('%s' and '%s')", path, o);
    else path = o;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  const bool quiet = opt.quiet;
  if (!path) return a.fail("no recording given (see backreach replay --help)"), 2;

  auto rp = std::make_unique<fw::rec::Replayer>();
  fw::ErrorText err;
  if (rp->open(path, &err) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach replay: %s\n", err.text);
    return 1;
  }
  const fw::rec::BuildCheck build = fw::rec::checkBuild(rp->reader());
  for (uint32_t i = 0; i < build.count; ++i)
    std::fprintf(stderr, "backreach replay: %s (%s): %s\n", fw::rec::buildNoteLevelName(build.notes[i].level),
                 build.notes[i].what, build.notes[i].text);
  if (build.refuse()) {
    if (!accept_mismatch) {
      std::fprintf(stderr, "backreach replay: refused (--accept-build-mismatch replays it anyway)\n");
      return 3;
    }
    std::fprintf(stderr, "backreach replay: WARNING: replaying anyway; its results are not the kiosk's\n");
  }
  if (physics) {
    fw::ErrorText why;
    if (rp->enablePhysics(rt::phys::PhysicsConfig{}, &why) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach replay: physics: %s\n", !why.empty() ? why.text : "init failed");
      return 1;
    }
  }
  const fw::rec::RecordingReader& rd = rp->reader();
  if (rd.configKeysMissing() > 0)
    std::fprintf(stderr, "backreach replay: %u configuration keys absent from the recording; using defaults\n",
                 rd.configKeysMissing());

  Json j(stdout);
  FramePacer pacer(opt.paced);
  drv::PosixClock& wall = pacer.wall();
  StageTimes times;
  uint32_t frames = 0, eyes = 0, marks = 0, hands = 0;
  fw::rec::ReadItem it;
  fw::rec::EndTotals end{};
  bool is_frame = false;
  rt::FrameResult r;
  fw::Status s;
  const int64_t t_start = wall.nowNs();
  while ((s = rp->step(it, r, is_frame, &err)) == fw::Status::Ok) {
    if (it.type == fw::rec::kChunkEnd) end = it.end;
    if (it.type == fw::rec::kChunkEyes) {
      ++eyes;
      if (!quiet) {
        j.beginObject();
        j.beginObject("eyes");
        j.kv("t_ms", double(it.eyes.t_ns) * 1e-6);
        j.kv("left", it.eyes.left);
        j.kv("right", it.eyes.right);
        j.kv("tracked", it.eyes.tracked != 0);
        j.endObject();
        j.endObject();
        j.line();
      }
    }
    if (it.type == fw::rec::kChunkMark) {
      ++marks;
      if (!quiet) {
        j.beginObject();
        j.beginObject("mark");
        j.kv("reason", fw::rec::markReasonName(it.mark.reason));
        j.kv("frame", it.mark.seq);
        j.kv("t_ms", double(it.mark.t_ns) * 1e-6);
        j.kv("frames_before", it.mark.pre_frames);
        j.kv("frames_after", it.mark.post_frames);
        j.endObject();
        j.endObject();
        j.line();
      }
    }
    if (!is_frame) continue;
    if (pacer.paced()) pacer.keepRecordedPace(r.t_capture_ns);
    ++frames;
    hands += r.hand;
    if (r.reason != rt::NoHandReason::LearningBackground) times.add(r);
    if (quiet) continue;
    j.beginObject();
    writeFrameHead(j, "frame", r);
    if (timing) {
      beginFrameTimes(j, r);
      j.endObject();
    }
    j.endObject();
    j.line();
  }
  const bool complete = s == fw::Status::NotReady;
  const double wall_s = double(wall.nowNs() - t_start) * 1e-9;
  char hash[24], ph_hash[24];
  std::snprintf(hash, sizeof hash, "%016" PRIx64, rp->hash().value());
  Summary sum;
  if (const rt::phys::PhysicsStage* ph = rp->physics()) {
    std::snprintf(ph_hash, sizeof ph_hash, "%016" PRIx64, ph->stateHash());
    SummaryPart& d = sum.add(SummaryPart::kObject, "dice");
    std::snprintf(d.lead, sizeof d.lead, "replay: dice ");
    d.rows.u(R | T, "moved", "%llu moved", ph->movedCount(), "")
        .u(R | T, "fallen", "%llu fallen", ph->fallenCount())
        .u(R | T, "count", "of %llu", ph->dieCount(), " ")
        .s(R | T, "state_hash", "physics state hash %s", ph_hash, "; ");
  }
  {
    SummaryPart& p = sum.add();
    std::snprintf(p.lead, sizeof p.lead, "replay: ");
    p.rows.s(R, "file", nullptr, path)
        .s(R, "serial", nullptr, rd.info().serial)
        .b(R, "black_box", (rd.fileFlags() & fw::rec::kFileFlagBlackBox) != 0)
        .u(R | T, "frames", "%llu frames", frames, "")
        .u(R | T, "frames_with_hand", "(%llu with a hand)", hands, " ")
        .u(R, "eyes", nullptr, eyes)
        .u(R, "marks", nullptr, marks)
        .s(R | T, "result_hash", "hash %s", hash, ", ")
        .b(R, "complete", complete);
  }
  {
    SummaryPart& p = sum.add();
    p.text = p.json = !complete;
    std::snprintf(p.lead, sizeof p.lead, "backreach replay: ");
    p.rows.s(R | T, "error", "%s", err.text);
  }
  if (rd.sawEnd()) {
    SummaryPart& p = sum.add(SummaryPart::kObject, "recorded");
    p.text = false;
    p.rows.u(R, "frames", nullptr, end.frames)
        .u(R, "dropped", nullptr, end.dropped)
        .s(R, "stop", nullptr, fw::rec::stopReasonName(end.stop))
        .u(R, "bytes", nullptr, end.bytes);
  }
  if (timing) {
    SummaryPart& p = sum.add();
    p.text = false;
    p.rows.f(R, "wall_s", nullptr, wall_s);
  }
  j.beginObject();
  j.beginObject("summary");
  sum.writeJson(j);
  writeBuild(j, rd, build);
  if (timing) times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  sum.writeText(stderr);
  return complete ? 0 : 1;
}

}  // namespace cli
