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

// The command's options: the recording and how to replay it.
struct ReplayOptions {
  const char* path = nullptr;
  CommonOptions opt;
  bool timing = true, physics = true, accept_mismatch = false;
};

// Returns -1 to go on, else the exit status (help, or a usage error already reported).
int parseReplayOptions(Args& a, ReplayOptions& o) {
  o.opt.accepts = CommonOptions::kPaced | CommonOptions::kQuiet;
  const int prc = parseOptions(a, o.opt, nullptr, kUsage, [&](const char* opt) {
    bool ok = true;
    if (!std::strcmp(opt, "--no-timing")) o.timing = false;
    else if (!std::strcmp(opt, "--no-physics")) o.physics = false;
    else if (!std::strcmp(opt, "--accept-build-mismatch")) o.accept_mismatch = true;
    else if (opt[0] == '-' && opt[1] != 0) return 0;
    else if (o.path) ok = a.fail("one recording at a time ('%s' and '%s')", o.path, opt);
    else o.path = opt;
    return ok ? 1 : -1;
  });
  if (prc >= 0) return prc;
  if (!o.path) return a.fail("no recording given (see backreach replay --help)"), 2;
  return -1;
}

// Opens the recording and compares its build with this one's (the notes on stderr); the physics when asked.
// Returns -1 to go on, else the exit status (1 unreadable, 3 refused).
int openRecording(const ReplayOptions& o, fw::rec::Replayer& rp, fw::rec::BuildCheck& build) {
  fw::ErrorText err;
  if (rp.open(o.path, &err) != fw::Status::Ok) {
    std::fprintf(stderr, "backreach replay: %s\n", err.text);
    return 1;
  }
  build = fw::rec::checkBuild(rp.reader());
  for (uint32_t i = 0; i < build.count; ++i)
    std::fprintf(stderr, "backreach replay: %s (%s): %s\n", fw::rec::buildNoteLevelName(build.notes[i].level),
                 build.notes[i].what, build.notes[i].text);
  if (build.refuse()) {
    if (!o.accept_mismatch) {
      std::fprintf(stderr, "backreach replay: refused (--accept-build-mismatch replays it anyway)\n");
      return 3;
    }
    std::fprintf(stderr, "backreach replay: WARNING: replaying anyway; its results are not the kiosk's\n");
  }
  if (o.physics) {
    fw::ErrorText why;
    if (rp.enablePhysics(rt::phys::PhysicsConfig{}, &why) != fw::Status::Ok) {
      std::fprintf(stderr, "backreach replay: physics: %s\n", !why.empty() ? why.text : "init failed");
      return 1;
    }
  }
  const fw::rec::RecordingReader& rd = rp.reader();
  if (rd.configKeysMissing() > 0)
    std::fprintf(stderr, "backreach replay: %u configuration keys absent from the recording; using defaults\n",
                 rd.configKeysMissing());
  return -1;
}

// What the replay counted; `complete`: it reached the end chunk, else `err` says why it stopped.
struct ReplayTally {
  StageTimes times;
  uint32_t frames = 0, eyes = 0, marks = 0, hands = 0;
  fw::rec::EndTotals end{};
  bool complete = false;
  fw::ErrorText err;
  double wall_s = 0;
};

void writeEyesLine(Json& j, const fw::rec::ReadItem& it) {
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

void writeMarkLine(Json& j, const fw::rec::ReadItem& it) {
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

// Every chunk of the recording, in order: a line per frame, eye observation and mark unless --quiet.
void replayChunks(const ReplayOptions& o, fw::rec::Replayer& rp, Json& j, ReplayTally& t) {
  FramePacer pacer(o.opt.paced);
  drv::PosixClock& wall = pacer.wall();
  fw::rec::ReadItem it;
  bool is_frame = false;
  rt::FrameResult r;
  fw::Status s;
  const int64_t t_start = wall.nowNs();
  while ((s = rp.step(it, r, is_frame, &t.err)) == fw::Status::Ok) {
    if (it.type == fw::rec::kChunkEnd) t.end = it.end;
    if (it.type == fw::rec::kChunkEyes) {
      ++t.eyes;
      if (!o.opt.quiet) writeEyesLine(j, it);
    }
    if (it.type == fw::rec::kChunkMark) {
      ++t.marks;
      if (!o.opt.quiet) writeMarkLine(j, it);
    }
    if (!is_frame) continue;
    if (pacer.paced()) pacer.keepRecordedPace(r.t_capture_ns);
    ++t.frames;
    t.hands += r.hand;
    if (r.reason != rt::NoHandReason::LearningBackground) t.times.add(r);
    if (o.opt.quiet) continue;
    j.beginObject();
    writeFrameHead(j, "frame", r);
    if (o.timing) {
      beginFrameTimes(j, r);
      j.endObject();
    }
    j.endObject();
    j.line();
  }
  t.complete = s == fw::Status::NotReady;
  t.wall_s = double(wall.nowNs() - t_start) * 1e-9;
}

// The exit summary: one JSON line on stdout ("build" and "time_us" beside the tables) and the text on stderr.
void reportReplay(const ReplayOptions& o, const fw::rec::Replayer& rp, const fw::rec::BuildCheck& build,
                  const ReplayTally& t, Json& j) {
  const fw::rec::RecordingReader& rd = rp.reader();
  char hash[24], ph_hash[24];
  std::snprintf(hash, sizeof hash, "%016" PRIx64, rp.hash().value());
  Summary sum;
  if (const rt::phys::PhysicsStage* ph = rp.physics()) {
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
    p.rows.s(R, "file", nullptr, o.path)
        .s(R, "serial", nullptr, rd.info().serial)
        .b(R, "black_box", (rd.fileFlags() & fw::rec::kFileFlagBlackBox) != 0)
        .u(R | T, "frames", "%llu frames", t.frames, "")
        .u(R | T, "frames_with_hand", "(%llu with a hand)", t.hands, " ")
        .u(R, "eyes", nullptr, t.eyes)
        .u(R, "marks", nullptr, t.marks)
        .s(R | T, "result_hash", "hash %s", hash, ", ")
        .b(R, "complete", t.complete);
  }
  {
    SummaryPart& p = sum.add();
    p.text = p.json = !t.complete;
    std::snprintf(p.lead, sizeof p.lead, "backreach replay: ");
    p.rows.s(R | T, "error", "%s", t.err.text);
  }
  if (rd.sawEnd()) {
    SummaryPart& p = sum.add(SummaryPart::kObject, "recorded");
    p.text = false;
    p.rows.u(R, "frames", nullptr, t.end.frames)
        .u(R, "dropped", nullptr, t.end.dropped)
        .s(R, "stop", nullptr, fw::rec::stopReasonName(t.end.stop))
        .u(R, "bytes", nullptr, t.end.bytes);
  }
  if (o.timing) {
    SummaryPart& p = sum.add();
    p.text = false;
    p.rows.f(R, "wall_s", nullptr, t.wall_s);
  }
  j.beginObject();
  j.beginObject("summary");
  sum.writeJson(j);
  writeBuild(j, rd, build);
  if (o.timing) t.times.write(j, "time_us");
  j.endObject();
  j.endObject();
  j.line();
  sum.writeText(stderr);
}

}  // namespace

int cmdReplay(int argc, char** argv) {
  Args a("replay", argc, argv);
  ReplayOptions o;
  if (const int prc = parseReplayOptions(a, o); prc >= 0) return prc;
  auto rp = std::make_unique<fw::rec::Replayer>();
  fw::rec::BuildCheck build;
  if (const int orc = openRecording(o, *rp, build); orc >= 0) return orc;
  Json j(stdout);
  auto t = std::make_unique<ReplayTally>();
  replayChunks(o, *rp, j, *t);
  reportReplay(o, *rp, build, *t, j);
  return t->complete ? 0 : 1;
}

}  // namespace cli
