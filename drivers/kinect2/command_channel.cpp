#include "drivers/kinect2/command_channel.hpp"

#include <cstdio>
#include <cstring>

namespace kinect2 {

namespace {
uint32_t rd32(const uint8_t* p) {
  return p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}
void wr32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}
constexpr std::size_t kFirmwareRecordBytes = 16;
constexpr std::size_t kFirmwareMainRecord = 3;
}  // namespace

std::size_t encodeCommand(uint32_t sequence, uint32_t command, uint32_t max_answer, const uint32_t* params, int nparams,
                          uint8_t* out) {
  wr32(out + 0, kCommandMagic);
  wr32(out + 4, sequence);
  wr32(out + 8, max_answer);
  wr32(out + 12, command);
  wr32(out + 16, 0);
  for (int i = 0; i < nparams; ++i) wr32(out + kCommandHeaderBytes + 4 * i, params[i]);
  return kCommandHeaderBytes + 4 * static_cast<std::size_t>(nparams);
}

bool decodeCompletion(const uint8_t* p, std::size_t n, uint32_t& sequence_out) {
  if (n != kCompletionBytes || rd32(p) != kCompletionMagic) return false;
  sequence_out = rd32(p + 4);
  return true;
}

void encodeCompletion(uint32_t sequence, uint8_t* out) {
  std::memset(out, 0, kCompletionBytes);
  wr32(out, kCompletionMagic);
  wr32(out + 4, sequence);
}

fw::Status CommandChannel::once(uint32_t command, const uint32_t* params, int nparams, uint32_t max_answer,
                                uint32_t min_answer, uint8_t* answer, std::size_t cap, std::size_t& got) {
  got = 0;
  uint8_t cmd[kCommandHeaderBytes + 4 * kMaxCommandParams];
  const uint32_t seq = ++sequence_;
  const std::size_t len = encodeCommand(seq, command, max_answer, params, nparams, cmd);
  FW_TRY(pipe_.bulkOut(cmd, len, policy_.timeout_ms));
  if (max_answer > 0) {
    const std::size_t want = max_answer < cap ? max_answer : cap;
    FW_TRY(pipe_.bulkIn(answer, want, got, policy_.timeout_ms));
    uint32_t s;
    if (got < min_answer || decodeCompletion(answer, got, s)) return fw::Status::BadData;
  }
  uint8_t done[kCompletionBytes + 16];
  std::size_t n = 0;
  FW_TRY(pipe_.bulkIn(done, sizeof done, n, policy_.timeout_ms));
  uint32_t s = 0;
  if (!decodeCompletion(done, n, s) || s != seq) return fw::Status::BadData;
  return fw::Status::Ok;
}

fw::Status CommandChannel::execute(uint32_t command, const uint32_t* params, int nparams, uint32_t max_answer,
                                   uint32_t min_answer, uint8_t* answer, std::size_t cap, std::size_t& got) {
  if (nparams < 0 || nparams > kMaxCommandParams || (max_answer > 0 && (answer == nullptr || cap < min_answer)))
    return fw::Status::InvalidArg;
  fw::Status last = fw::Status::IoError;
  for (uint32_t a = 0; a < policy_.attempts; ++a) {
    ++c_.attempts;
    last = once(command, params, nparams, max_answer, min_answer, answer, cap, got);
    if (last == fw::Status::Ok) {
      ++c_.transactions;
      return last;
    }
    if (last == fw::Status::Timeout) ++c_.timeouts;
    if (last == fw::Status::BadData) ++c_.bad_answers;
    if (last == fw::Status::Disconnected) return last;
  }
  return last;
}

const char* startStepName(StartStep s) {
  switch (s) {
    case StartStep::None: return "none";
    case StartStep::IsochDelay: return "set isochronous delay";
    case StartStep::SetSel: return "set U1/U2 exit latencies";
    case StartStep::DepthIdle: return "depth interface idle";
    case StartStep::U1Enable: return "enable U1 link state";
    case StartStep::U2Enable: return "enable U2 link state";
    case StartStep::FunctionSuspend: return "suspend the video function";
    case StartStep::FunctionResume: return "resume the video function";
    case StartStep::FirmwareVersion: return "read firmware version";
    case StartStep::Serial: return "read serial number";
    case StartStep::DepthParams: return "read depth camera parameters";
    case StartStep::P0Tables: return "read P0 tables";
    case StartStep::InitStreams: return "initialise streams";
    case StartStep::StartStream: return "start depth stream";
  }
  return "?";
}

bool parseSerial(const uint8_t* p, std::size_t n, char* out, std::size_t out_cap) {
  if (out_cap == 0) return false;
  std::size_t k = 0;
  for (std::size_t i = 0; i + 1 < n && k + 1 < out_cap; i += 2) {
    const uint16_t c = static_cast<uint16_t>(p[i] | (p[i + 1] << 8));
    if (c == 0) break;
    if (c < 0x20 || c > 0x7e) {
      out[0] = 0;
      return false;
    }
    out[k++] = static_cast<char>(c);
  }
  out[k] = 0;
  return k > 0;
}

bool parseFirmwareVersion(const uint8_t* p, std::size_t n, char* out, std::size_t out_cap) {
  if (n < (kFirmwareMainRecord + 1) * kFirmwareRecordBytes || out_cap == 0) return false;
  const uint8_t* r = p + kFirmwareMainRecord * kFirmwareRecordBytes;
  const uint32_t maj_min = rd32(r), rev = rd32(r + 4), build = rd32(r + 8);
  const int w = std::snprintf(out, out_cap, "%u.%u.%u.%u", maj_min >> 16, maj_min & 0xffffu, rev, build);
  return w > 0 && static_cast<std::size_t>(w) < out_cap;
}

fw::Status runStartup(CommandChannel& ch, uint8_t* p0, std::size_t p0_cap, uint8_t* scratch, std::size_t scratch_cap,
                      StartupInfo& info) {
  info = StartupInfo{};
  if (p0 == nullptr || p0_cap < kP0TablesBytes || scratch == nullptr || scratch_cap < 4096)
    return fw::Status::InvalidArg;
  std::size_t got = 0;
  auto fail = [&info](StartStep step, fw::Status s) {
    info.failed = step;
    info.failed_status = s;
    return s;
  };
  fw::Status s = ch.execute(kCmdReadFirmwareVersions, nullptr, 0, 0x200, 4 * 16, scratch, scratch_cap, got);
  if (s != fw::Status::Ok) return fail(StartStep::FirmwareVersion, s);
  if (!parseFirmwareVersion(scratch, got, info.firmware, sizeof info.firmware))
    return fail(StartStep::FirmwareVersion, fw::Status::BadData);

  uint32_t page = kPageSerial;
  s = ch.execute(kCmdReadDataPage, &page, 1, 0x80, 2, scratch, scratch_cap, got);
  if (s != fw::Status::Ok) return fail(StartStep::Serial, s);
  if (!parseSerial(scratch, got, info.serial, sizeof info.serial)) return fail(StartStep::Serial, fw::Status::BadData);

  page = kPageDepthParams;
  s = ch.execute(kCmdReadDataPage, &page, 1, 0x1C0000, kDepthParamsMinBytes, scratch, scratch_cap, got);
  if (s != fw::Status::Ok) return fail(StartStep::DepthParams, s);
  s = parseDepthParams(scratch, got, info.params);
  if (s != fw::Status::Ok) return fail(StartStep::DepthParams, fw::Status::BadData);

  page = kPageP0Tables;
  s = ch.execute(kCmdReadDataPage, &page, 1, 0x1C0000, static_cast<uint32_t>(kP0TablesBytes), p0, p0_cap, got);
  if (s != fw::Status::Ok) return fail(StartStep::P0Tables, s);
  info.p0_bytes = got;

  s = ch.execute(kCmdInitStreams, nullptr, 0, 0, 0, nullptr, 0, got);
  if (s != fw::Status::Ok) return fail(StartStep::InitStreams, s);
  const uint32_t on = 1;
  s = ch.execute(kCmdSetStreaming, &on, 1, 0, 0, nullptr, 0, got);
  if (s != fw::Status::Ok) return fail(StartStep::StartStream, s);
  return fw::Status::Ok;
}

void runStop(CommandChannel& ch, uint8_t* scratch, std::size_t scratch_cap) {
  (void)scratch;
  (void)scratch_cap;
  std::size_t got = 0;
  const uint32_t off = 0;
  (void)ch.execute(kCmdSetStreaming, &off, 1, 0, 0, nullptr, 0, got);
  (void)ch.execute(kCmdStop, nullptr, 0, 0, 0, nullptr, 0, got);
}

}  // namespace kinect2
