#include "firmware/log/miss_log_writer.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <systemd/sd-journal.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdio>
#include <cstring>
#include <ctime>

namespace fw::log {
namespace {

int64_t monoNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}
int64_t wallNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

bool writeAll(int fd, const uint8_t* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

// Reads a small text file into buf (NUL-terminated); false when unreadable.
bool readSmall(const char* path, char* buf, size_t size) {
  if (!path || !*path) return false;
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const ssize_t n = ::read(fd, buf, size - 1);
  ::close(fd);
  if (n <= 0) return false;
  buf[n] = 0;
  return true;
}

int32_t toUs(int64_t ns, int32_t cap = INT32_MAX) {
  const int64_t us = ns / 1000;
  return us > cap ? cap : (us < -cap ? -cap : static_cast<int32_t>(us));
}

}  // namespace

#ifndef BR_FIRMWARE_VERSION
#define BR_FIRMWARE_VERSION "unknown"
#endif
const char* firmwareVersion() { return BR_FIRMWARE_VERSION; }

void systemSerial(char* out, size_t cap) {
  char buf[128];
  const char* src = nullptr;
  if (readSmall("/sys/firmware/devicetree/base/serial-number", buf, sizeof buf)) {
    src = buf;
  } else if (readSmall("/etc/machine-id", buf, sizeof buf)) {
    buf[16] = 0;
    src = buf;
  }
  // Printable characters up to the first NUL or line end.
  size_t n = 0;
  for (; src && src[n] && n + 1 < cap && src[n] > ' ' && src[n] < 127; ++n) out[n] = src[n];
  if (n == 0) std::snprintf(out, cap, "unknown");
  else out[n] = 0;
}

bool JournalSummarySink::send(const Summary& s) {
  const int rc = sd_journal_send(
      "MESSAGE=deadline log: %llu new records (%llu misses) in the last interval; %llu records, %llu misses "
      "since start; ring drops %llu; most blamed stage %s (%u); slowest frame %u us",
      static_cast<unsigned long long>(s.new_records), static_cast<unsigned long long>(s.new_misses),
      static_cast<unsigned long long>(s.total_records), static_cast<unsigned long long>(s.total_misses),
      static_cast<unsigned long long>(s.dropped), s.worst_stage, s.worst_stage_count, s.worst_frame_us, "MESSAGE_ID=%s",
      kMissSummaryMessageId, "PRIORITY=%d", s.new_misses ? 4 : 5, "BACKREACH_NEW_MISSES=%llu",
      static_cast<unsigned long long>(s.new_misses), "BACKREACH_TOTAL_MISSES=%llu",
      static_cast<unsigned long long>(s.total_misses), "BACKREACH_RING_DROPS=%llu",
      static_cast<unsigned long long>(s.dropped), "BACKREACH_BLAMED_STAGE=%s", s.worst_stage, nullptr);
  return rc >= 0;
}

MissLogWriter::~MissLogWriter() { stop(); }

fw::Status MissLogWriter::open(const WriterConfig& config, const rt::exec::Executive& exec) {
  if (!config.path || !*config.path || config.max_bytes < kHeaderSize + kRecordSize || config.keep_files > 99)
    return fw::Status::InvalidArg;
  config_ = config;
  header_ = LogHeader{};
  header_.stage_count = static_cast<uint16_t>(exec.stageCount());
  header_.created_wall_ns = wallNs();
  header_.period_ns = exec.config().period_ns;
  for (uint32_t i = 0; i < exec.stageCount() && i < kMaxStages; ++i) {
    header_.budget_us[i] = static_cast<uint32_t>(exec.stageBudgetNs(static_cast<uint8_t>(i)) / 1000);
    std::snprintf(header_.names[i].data(), kStageNameBytes, "%s", exec.stageName(static_cast<uint8_t>(i)));
  }
  serial_.fill(0);
  firmware_.fill(0);
  if (config_.kiosk_serial) std::snprintf(serial_.data(), kIdentityBytes, "%s", config_.kiosk_serial);
  else systemSerial(serial_.data(), kIdentityBytes);
  std::snprintf(firmware_.data(), kIdentityBytes, "%s",
                config_.firmware_version ? config_.firmware_version : firmwareVersion());
  started_ = false;
  health_ = HealthSample{};
  kicks_pending_ = 0;
  kicks_written_ns_ = INT64_MIN;
  const fw::Status s = openFile();
  if (s != fw::Status::Ok) return s;
  if (config_.identity_records) {
    const int64_t wall = wallNs();
    writeEvent(EventRecord::kStart, 1, config_.after_watchdog_reset ? EventRecord::kAfterWatchdogReset : 0, wall);
    identity_hour_ = wall / 3'600'000'000'000;
    started_ = true;
  }
  return fw::Status::Ok;
}

bool MissLogWriter::append(const uint8_t* rec) {
  // One write() per record: with O_APPEND a crash leaves at most this one record incomplete.
  if (!writeAll(fd_, rec, kRecordSize)) {
    last_errno_ = errno;
    ++counters_.write_errors;
    return false;
  }
  if (config_.sync_each_record) (void)fdatasync(fd_);
  file_bytes_ += kRecordSize;
  return true;
}

void MissLogWriter::writeEvent(uint8_t kind, uint32_t count, uint8_t flags, int64_t wall_ns) {
  if (fd_ < 0 || file_bytes_ + kRecordSize > config_.max_bytes) {
    if (rotate() != fw::Status::Ok) {  // (a rotation writes its own identity record first)
      ++counters_.write_errors;
      return;
    }
  }
  appendEvent(kind, count, flags, wall_ns);
}

void MissLogWriter::appendEvent(uint8_t kind, uint32_t count, uint8_t flags, int64_t wall_ns) {
  EventRecord e;
  e.kind = kind;
  e.flags = flags;
  e.count = count;
  e.t_wall_ns = wall_ns;
  e.t_mono_ns = monoNs();
  e.frames = health_.frames > last_frame_ ? health_.frames : last_frame_;
  e.misses = total_misses_;
  e.config_hash = config_.config_hash;
  e.firmware = firmware_;
  e.serial = serial_;
  uint8_t buf[kRecordSize];
  encodeEvent(e, buf);
  if (append(buf)) ++counters_.events;
}

void MissLogWriter::maybeIdentity(int64_t wall_ns, bool flush) {
  if (!config_.identity_records || !started_) return;
  if (config_.health) {
    HealthSample now;
    config_.health(config_.health_ctx, &now);
    auto rise = [](uint64_t a, uint64_t b) {
      return b > a ? static_cast<uint32_t>(b - a > 0xffffffffu ? 0xffffffffu : b - a) : 0u;
    };
    if (const uint32_t n = rise(health_.camera_lost, now.camera_lost))
      writeEvent(EventRecord::kCameraLost, n, 0, wall_ns);
    if (const uint32_t n = rise(health_.camera_back, now.camera_back))
      writeEvent(EventRecord::kCameraBack, n, 0, wall_ns);
    kicks_pending_ += rise(health_.kicks_withheld, now.kicks_withheld);
    health_ = now;
    // Kicks are withheld on every check while a thread is faulted: one record a second at most.
    if (kicks_pending_ && (flush || kicks_written_ns_ == INT64_MIN || wall_ns - kicks_written_ns_ >= 1'000'000'000)) {
      writeEvent(EventRecord::kKicksWithheld,
                 static_cast<uint32_t>(kicks_pending_ > 0xffffffffu ? 0xffffffffu : kicks_pending_), 0, wall_ns);
      kicks_pending_ = 0;
      kicks_written_ns_ = wall_ns;
    }
  }
  const int64_t hour = wall_ns / 3'600'000'000'000;
  if (hour != identity_hour_) {
    identity_hour_ = hour;
    writeEvent(EventRecord::kHourly, 1, 0, wall_ns);
  }
}

fw::Status MissLogWriter::openFile() {
  fd_ = ::open(config_.path, O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  if (fd_ < 0) {
    last_errno_ = errno;
    return fw::Status::IoError;
  }
  struct stat st {};
  if (fstat(fd_, &st) != 0) {
    last_errno_ = errno;
    ::close(fd_);
    fd_ = -1;
    return fw::Status::IoError;
  }
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size >= kHeaderSize) {
    uint8_t hb[kHeaderSize];
    LogHeader existing;
    const bool read_ok = ::pread(fd_, hb, kHeaderSize, 0) == static_cast<ssize_t>(kHeaderSize);
    bool same = read_ok && decodeHeader(hb, existing) && existing.version == header_.version &&
                existing.stage_count == header_.stage_count && existing.period_ns == header_.period_ns;
    for (uint32_t i = 0; same && i < header_.stage_count; ++i)
      same = std::strncmp(existing.names[i].data(), header_.names[i].data(), kStageNameBytes) == 0;
    if (same) {
      // Keep appending; cut an incomplete record a crash left at the end so records stay aligned.
      const uint64_t whole = kHeaderSize + (size - kHeaderSize) / kRecordSize * kRecordSize;
      if (whole != size) {
        if (ftruncate(fd_, static_cast<off_t>(whole)) == 0) counters_.repaired_bytes += size - whole;
      }
      file_bytes_ = whole;
      return fw::Status::Ok;
    }
  }
  if (size > 0) return rotate();  // another layout, or a damaged header: keep it as FILE.1, start afresh
  uint8_t hb[kHeaderSize];
  encodeHeader(header_, hb);
  if (!writeAll(fd_, hb, kHeaderSize)) {
    last_errno_ = errno;
    return fw::Status::IoError;
  }
  file_bytes_ = kHeaderSize;
  return fw::Status::Ok;
}

fw::Status MissLogWriter::rotate() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  char from[PATH_MAX], to[PATH_MAX];
  if (config_.keep_files == 0) {
    ::unlink(config_.path);
  } else {
    for (uint32_t i = config_.keep_files; i >= 1; --i) {
      if (i == 1) std::snprintf(from, sizeof from, "%s", config_.path);
      else std::snprintf(from, sizeof from, "%s.%u", config_.path, i - 1);
      std::snprintf(to, sizeof to, "%s.%u", config_.path, i);
      (void)::rename(from, to);  // missing older files are fine
    }
  }
  ++counters_.rotations;
  fd_ = ::open(config_.path, O_RDWR | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0640);
  if (fd_ < 0) {
    last_errno_ = errno;
    return fw::Status::IoError;
  }
  uint8_t hb[kHeaderSize];
  header_.created_wall_ns = wallNs();
  encodeHeader(header_, hb);
  if (!writeAll(fd_, hb, kHeaderSize)) {
    last_errno_ = errno;
    return fw::Status::IoError;
  }
  file_bytes_ = kHeaderSize;
  if (started_ && file_bytes_ + 2 * kRecordSize <= config_.max_bytes) {
    // Every file names its kiosk: an identity record heads each rotated-in file.
    appendEvent(EventRecord::kHourly, 1, 0, header_.created_wall_ns);
  }
  return fw::Status::Ok;
}

void MissLogWriter::sampleSystem(int64_t now_ns) {
  if (sampled_at_ns_ >= 0 && now_ns - sampled_at_ns_ < 1'000'000'000) return;
  sampled_at_ns_ = now_ns;
  char buf[128];
  temp_dc_ = -32768;
  if (readSmall(config_.thermal_path, buf, sizeof buf)) {
    const long milli = std::strtol(buf, nullptr, 10);  // millidegrees Celsius
    if (milli > -100000 && milli < 200000) temp_dc_ = static_cast<int16_t>(milli / 100);
  }
  load_x100_ = 0xffff;
  if (readSmall(config_.loadavg_path, buf, sizeof buf)) {
    const double l = std::strtod(buf, nullptr);
    if (l >= 0 && l < 600) load_x100_ = static_cast<uint16_t>(l * 100 + 0.5);
  }
}

void MissLogWriter::writeRecord(const rt::exec::FrameRecord& r) {
  const int64_t mono = monoNs();
  sampleSystem(mono);
  MissRecord m;
  m.frame = r.frame;
  m.t_release_ns = r.t_release_ns;
  m.t_end_ns = r.t_end_ns;
  m.t_wall_ns = wallNs() - (mono - r.t_end_ns);
  m.flags = r.flags;
  m.blamed = r.blamed;
  m.faulted = r.faulted;
  m.stage_count = r.stage_count;
  m.wake_us = toUs(r.t_start_ns - r.t_release_ns);
  m.sensor_age_us = toUs(r.sensor_age_ns);
  m.latency_us = r.latency_ns < 0 ? -1 : toUs(r.latency_ns);
  m.skipped_periods = static_cast<uint16_t>(r.skipped_periods > 0xffff ? 0xffff : r.skipped_periods);
  m.cpu_temp_dc = temp_dc_;
  m.load_x100 = load_x100_;
  m.dropped_before = static_cast<uint16_t>(r.dropped_before > 0xffff ? 0xffff : r.dropped_before);
  for (uint32_t i = 0; i < kMaxStages; ++i)
    m.stage_us[i] = static_cast<uint32_t>(r.stage_ns[i] > 0 ? r.stage_ns[i] / 1000 : 0);
  m.period_us = static_cast<uint32_t>(header_.period_ns / 1000);
  m.point_budget = r.point_budget;

  if (fd_ < 0 || file_bytes_ + kRecordSize > config_.max_bytes) {
    if (rotate() != fw::Status::Ok) {
      ++counters_.write_errors;
      return;
    }
  }
  uint8_t buf[kRecordSize];
  encodeRecord(m, buf);
  if (!append(buf)) return;
  ++counters_.written;
  if (r.frame + 1 > last_frame_) last_frame_ = r.frame + 1;
  ++total_records_;
  ++new_records_;
  if (r.flags & rt::exec::FrameRecord::kMissed) {
    ++total_misses_;
    ++new_misses_;
  }
  const uint32_t ft = static_cast<uint32_t>(m.frameTimeUs() > 0 ? m.frameTimeUs() : 0);
  if (ft > new_worst_us_) new_worst_us_ = ft;
  ++new_blame_[r.blamed < kMaxStages ? r.blamed : kMaxStages];
}

uint32_t MissLogWriter::drain() {
  uint32_t n = 0;
  rt::exec::FrameRecord r;
  while (ring_.pop(r)) {
    writeRecord(r);
    ++n;
  }
  return n;
}

void MissLogWriter::maybeSummarise(int64_t now_ns, bool force) {
  if (!config_.summary) return;
  if (!force && now_ns - last_summary_ns_ < config_.journal_interval_ns) return;
  if (new_records_ == 0 && ring_.drops() == 0) return;
  SummarySink::Summary s;
  s.new_records = new_records_;
  s.total_records = total_records_;
  s.new_misses = new_misses_;
  s.total_misses = total_misses_;
  s.dropped = ring_.drops();
  s.worst_frame_us = new_worst_us_;
  uint32_t best = kMaxStages;
  for (uint32_t i = 0; i < kMaxStages; ++i)
    if (new_blame_[i] > 0 && (best == kMaxStages || new_blame_[i] > new_blame_[best])) best = i;
  if (best < kMaxStages) {
    s.worst_stage = header_.names[best].data();
    s.worst_stage_count = new_blame_[best];
  }
  if (config_.summary->send(s)) ++counters_.summaries;
  else ++counters_.summary_errors;
  last_summary_ns_ = now_ns;
  new_records_ = new_misses_ = 0;
  new_worst_us_ = 0;
  new_blame_.fill(0);
}

fw::Status MissLogWriter::start(int64_t poll_ns) {
  if (fd_ < 0) return fw::Status::NotReady;
  if (running_.exchange(true)) return fw::Status::Busy;
  last_summary_ns_ = monoNs();
  thread_ = std::thread([this, poll_ns] {
    while (running_.load(std::memory_order_relaxed)) {
      if (config_.heartbeat) config_.heartbeat(config_.heartbeat_ctx);
      drain();
      maybeSummarise(monoNs());
      maybeIdentity(wallNs());
      timespec ts{static_cast<time_t>(poll_ns / 1'000'000'000), static_cast<long>(poll_ns % 1'000'000'000)};
      nanosleep(&ts, nullptr);
    }
    drain();
    maybeSummarise(monoNs(), true);
    maybeIdentity(wallNs());
  });
  return fw::Status::Ok;
}

void MissLogWriter::stop() {
  if (running_.exchange(false) && thread_.joinable()) thread_.join();
  if (fd_ >= 0) {
    drain();
    if (config_.identity_records && started_) {
      maybeIdentity(wallNs(), true);
      writeEvent(EventRecord::kStop, 1, 0, wallNs());
      started_ = false;
    }
    (void)fdatasync(fd_);
    ::close(fd_);
    fd_ = -1;
  }
}

}  // namespace fw::log
