#include "firmware/record/replay.hpp"

#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace fw::rec {

namespace {
void note(BuildCheck& c, BuildNote::Level level, const char* what, const char* fmt, ...)
    __attribute__((format(printf, 4, 5)));
void note(BuildCheck& c, BuildNote::Level level, const char* what, const char* fmt, ...) {
  if (c.count >= BuildCheck::kMaxNotes) return;
  BuildNote& n = c.notes[c.count++];
  n.level = level;
  n.what = what;
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(n.text, sizeof n.text, fmt, ap);
  va_end(ap);
}
}  // namespace

bool BuildCheck::refuse() const {
  for (uint32_t i = 0; i < count; ++i)
    if (notes[i].level == BuildNote::Level::Refuse) return true;
  return false;
}

const char* buildNoteLevelName(BuildNote::Level l) {
  switch (l) {
    case BuildNote::Level::Note: return "note";
    case BuildNote::Level::Warning: return "warning";
    case BuildNote::Level::Refuse: return "refuse";
  }
  return "?";
}

BuildCheck checkBuild(const RecordingReader& rd) {
  using L = BuildNote::Level;
  BuildCheck c;
  if (!rd.hasBuild()) {
    note(c, L::Warning, "stamp",
         "recorded before format 1.1: no build identity to check; replayed on another architecture or build, "
         "its results may differ from what the kiosk computed");
    return c;
  }
  // This build's stamp for the configuration as it replays it (keys absent from the file at their defaults).
  uint8_t conf[kConfigMaxBytes];
  const uint32_t n = encodeConfig(rd.params(), conf, sizeof conf);
  const BuildStamp own = ownBuildStamp(conf, n);
  const BuildStamp& b = rd.build();
  if (std::strcmp(b.fp_rules, own.fp_rules) != 0)
    note(c, L::Refuse, "fp_rules",
         "recorded with floating-point rules '%s', this build has '%s': the replay would compute other bits "
         "than the kiosk did and the physics would diverge",
         b.fp_rules, own.fp_rules);
  if (std::strcmp(b.firmware_version, own.firmware_version) != 0)
    note(c, L::Warning, "firmware",
         "recorded by firmware %s, replayed by %s: results may differ where the two versions differ",
         b.firmware_version, own.firmware_version);
  if (b.config_hash != rd.configHashRead())
    note(c, L::Warning, "config", "the configuration read (hash %016llx) is not the one recorded (%016llx)",
         static_cast<unsigned long long>(rd.configHashRead()), static_cast<unsigned long long>(b.config_hash));
  else if (n == 0 || own.config_hash != b.config_hash)
    note(c, L::Warning, "config",
         "this build's configuration differs from the recorded one (%u keys absent from the recording take this "
         "build's defaults): results may differ for that reason",
         rd.configKeysMissing());
  if (std::strcmp(b.arch, own.arch) != 0 && !c.refuse())
    note(c, L::Warning, "arch",
         "recorded on %s, replayed on %s with the same floating-point rules: the results are bit-identical", b.arch,
         own.arch);
  else if (std::strcmp(b.arch, own.arch) != 0)
    note(c, L::Warning, "arch", "recorded on %s, replayed on %s", b.arch, own.arch);
  return c;
}

Replayer::Replayer() = default;
Replayer::~Replayer() = default;

Status Replayer::open(const char* path, fw::ErrorText* err) {
  hash_ = {};
  FW_TRY(reader_.open(path, err));
  fw::ErrorText why;
  if (rt::validate(reader_.params(), &why) != Status::Ok)
    return fw::fail(err, Status::BadData, "%s: recorded configuration is invalid: %s", path, why.text);
  pipeline_ = std::make_unique<rt::Pipeline>(reader_.params(), clock_);
  if (pipeline_->reserveFor(reader_.info().width, reader_.info().height) != Status::Ok)
    return fw::fail(err, Status::NoSpace, "%s: no memory for the pipeline at %ux%u", path, reader_.info().width,
                    reader_.info().height);
  return Status::Ok;
}

Status Replayer::enablePhysics(const rt::phys::PhysicsConfig& c, fw::ErrorText* why) {
  physics_ = std::make_unique<rt::phys::PhysicsStage>();
  return physics_->init(c, why);
}

Status Replayer::step(ReadItem& item, rt::FrameResult& r, bool& is_frame, fw::ErrorText* err) {
  is_frame = false;
  if (!pipeline_) return fw::fail(err, Status::NotReady, "no recording open");
  FW_TRY(reader_.next(item, err));
  if (item.type != kChunkFrame) return Status::Ok;
  r = {};
  if (pipeline_->processFrame(reader_.view(), r) != Status::Ok)
    return fw::fail(err, Status::BadData, "chunk %u at byte %llu: the pipeline rejected frame %u", item.index,
                    (unsigned long long)item.offset, reader_.meta().seq);
  if (physics_ && physics_->step(r) != Status::Ok)
    return fw::fail(err, Status::NoSpace, "frame %u: the physics stage failed (arena exhausted; the scene was reset)",
                    reader_.meta().seq);
  hash_.add(r);
  is_frame = true;
  return Status::Ok;
}

}  // namespace fw::rec
