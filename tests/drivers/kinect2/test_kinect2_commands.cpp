// Kinect v2 command transactions and the start-up sequence against a scripted device on the bulk pipe:
// the encoding, the answers parsed, each step's retry budget (a timeout recovered within it, one that
// outlasts it naming the step), a wrong completion, a disconnect not retried; the USB 3 link and power
// requests on the control pipe, in their order and with their values, under the same policy.
#include <gtest/gtest.h>

#include <cstring>
#include <map>
#include <ostream>
#include <vector>

#include "drivers/kinect2/command_channel.hpp"
#include "drivers/kinect2/usb3_link.hpp"
#include "tests/drivers/kinect2/kinect2_scene.hpp"

using namespace kinect2;

namespace {

uint32_t rd32(const uint8_t* p) {
  return p[0] | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
}

// A device that answers the start-up commands; faults are injected per (command, page) key.
class ScriptedDevice final : public BulkPipe {
 public:
  std::map<uint32_t, int> timeouts;  // key -> how many attempts time out
  std::map<uint32_t, bool> wrong_completion;
  bool unplugged = false;
  std::vector<uint32_t> seen;  // keys of the commands received
  std::vector<uint8_t> p0 = [] {
    std::vector<uint8_t> v(kP0TablesBytes);
    for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<uint8_t>(i * 7 + (i >> 11));
    return v;
  }();

  static uint32_t key(uint32_t cmd, uint32_t page = 0) { return cmd << 8 | page; }

  fw::Status bulkOut(const uint8_t* d, std::size_t n, uint32_t) override {
    if (unplugged) return fw::Status::Disconnected;
    EXPECT_GE(n, kCommandHeaderBytes);
    EXPECT_EQ(rd32(d), kCommandMagic);
    const uint32_t seq = rd32(d + 4), cmd = rd32(d + 12);
    const uint32_t page = (cmd == kCmdReadDataPage && n >= 24) ? rd32(d + 20) : 0;
    const uint32_t k = key(cmd, page);
    seen.push_back(k);
    out_.clear();
    if (timeouts[k] > 0) {
      --timeouts[k];
      timing_out_ = true;
      return fw::Status::Ok;
    }
    timing_out_ = false;
    std::vector<uint8_t> ans;
    if (cmd == kCmdReadFirmwareVersions) {
      ans.assign(7 * 16, 0);
      const uint32_t v[3] = {(2u << 16) | 3u, 4u, 5u};
      std::memcpy(&ans[3 * 16], v, sizeof v);
    } else if (cmd == kCmdReadDataPage && page == kPageSerial) {
      const char* s = "012345614712";
      for (const char* c = s; *c; ++c) {
        ans.push_back(static_cast<uint8_t>(*c));
        ans.push_back(0);
      }
      ans.push_back(0);
      ans.push_back(0);
    } else if (cmd == kCmdReadDataPage && page == kPageDepthParams) {
      ans.assign(kDepthParamsBytes, 0);
      encodeDepthParams(kinect2_test::typicalParams(), ans.data());
    } else if (cmd == kCmdReadDataPage && page == kPageP0Tables) {
      ans = p0;
    }
    if (!ans.empty()) out_.push_back(ans);
    std::vector<uint8_t> done(kCompletionBytes);
    encodeCompletion(wrong_completion[k] ? seq + 7 : seq, done.data());
    out_.push_back(done);
    return fw::Status::Ok;
  }
  fw::Status bulkIn(uint8_t* d, std::size_t cap, std::size_t& got, uint32_t) override {
    got = 0;
    if (unplugged) return fw::Status::Disconnected;
    if (timing_out_ || out_.empty()) return fw::Status::Timeout;
    const std::vector<uint8_t> m = out_.front();
    out_.erase(out_.begin());
    got = m.size() < cap ? m.size() : cap;
    std::memcpy(d, m.data(), got);
    return fw::Status::Ok;
  }

 private:
  std::vector<std::vector<uint8_t>> out_;
  bool timing_out_ = false;
};

struct Buffers {
  std::vector<uint8_t> p0 = std::vector<uint8_t>(kP0TablesBytes + 64);
  std::vector<uint8_t> scratch = std::vector<uint8_t>(4096);
};

}  // namespace

TEST(Kinect2Commands, EncodingAndCompletion) {
  uint8_t b[kCommandHeaderBytes + 16];
  const uint32_t params[2] = {0x02, 0xabcdef01};
  ASSERT_EQ(encodeCommand(9, kCmdReadDataPage, 0x1C0000, params, 2, b), kCommandHeaderBytes + 8);
  EXPECT_EQ(rd32(b), 0x06022009u);
  EXPECT_EQ(rd32(b + 4), 9u);
  EXPECT_EQ(rd32(b + 8), 0x1C0000u);
  EXPECT_EQ(rd32(b + 12), 0x22u);
  EXPECT_EQ(rd32(b + 16), 0u);
  EXPECT_EQ(rd32(b + 24), 0xabcdef01u);
  uint8_t c[kCompletionBytes];
  encodeCompletion(42, c);
  uint32_t s = 0;
  EXPECT_TRUE(decodeCompletion(c, sizeof c, s));
  EXPECT_EQ(s, 42u);
  EXPECT_FALSE(decodeCompletion(c, sizeof c - 1, s));
  c[0] ^= 1;
  EXPECT_FALSE(decodeCompletion(c, sizeof c, s));
}

TEST(Kinect2Commands, AnswerParsers) {
  char out[32];
  const uint8_t serial[] = {'A', 0, 'B', 0, '7', 0, 0, 0, 'X', 0};
  ASSERT_TRUE(parseSerial(serial, sizeof serial, out, sizeof out));
  EXPECT_STREQ(out, "AB7");
  const uint8_t bad[] = {'A', 0, 0x07, 0};
  EXPECT_FALSE(parseSerial(bad, sizeof bad, out, sizeof out));
  std::vector<uint8_t> fwv(4 * 16, 0);
  const uint32_t v[3] = {(1u << 16) | 2u, 3u, 4u};
  std::memcpy(&fwv[48], v, sizeof v);
  ASSERT_TRUE(parseFirmwareVersion(fwv.data(), fwv.size(), out, sizeof out));
  EXPECT_STREQ(out, "1.2.3.4");
  EXPECT_FALSE(parseFirmwareVersion(fwv.data(), 63, out, sizeof out));
}

TEST(Kinect2Commands, StartupReadsEverythingInOrder) {
  ScriptedDevice dev;
  CommandChannel ch(dev, CommandPolicy{});
  Buffers b;
  StartupInfo info;
  ASSERT_EQ(runStartup(ch, b.p0.data(), b.p0.size(), b.scratch.data(), b.scratch.size(), info), fw::Status::Ok);
  EXPECT_STREQ(info.serial, "012345614712");
  EXPECT_STREQ(info.firmware, "2.3.4.5");
  EXPECT_EQ(info.params.fx, kinect2_test::typicalParams().fx);
  EXPECT_EQ(info.params.k2, kinect2_test::typicalParams().k2);
  ASSERT_EQ(info.p0_bytes, kP0TablesBytes);
  EXPECT_EQ(std::memcmp(b.p0.data(), dev.p0.data(), kP0TablesBytes), 0);
  EXPECT_EQ(info.failed, StartStep::None);
  const std::vector<uint32_t> order = {ScriptedDevice::key(kCmdReadFirmwareVersions),
                                       ScriptedDevice::key(kCmdReadDataPage, kPageSerial),
                                       ScriptedDevice::key(kCmdReadDataPage, kPageDepthParams),
                                       ScriptedDevice::key(kCmdReadDataPage, kPageP0Tables),
                                       ScriptedDevice::key(kCmdInitStreams),
                                       ScriptedDevice::key(kCmdSetStreaming)};
  EXPECT_EQ(dev.seen, order);
  EXPECT_EQ(ch.counters().transactions, 6u);
  EXPECT_EQ(ch.counters().attempts, 6u);
}

TEST(Kinect2Commands, TimeoutWithinTheBudgetIsRetried) {
  ScriptedDevice dev;
  dev.timeouts[ScriptedDevice::key(kCmdReadDataPage, kPageP0Tables)] = 2;
  CommandChannel ch(dev, CommandPolicy{10, 3});
  Buffers b;
  StartupInfo info;
  ASSERT_EQ(runStartup(ch, b.p0.data(), b.p0.size(), b.scratch.data(), b.scratch.size(), info), fw::Status::Ok);
  EXPECT_EQ(ch.counters().timeouts, 2u);
  EXPECT_EQ(ch.counters().attempts, 8u);
}

TEST(Kinect2Commands, AStepOutlastingItsBudgetNamesItself) {
  struct Case {
    uint32_t key;
    bool wrong_completion;
    StartStep step;
    fw::Status status;
  };
  const Case cases[] = {
      {ScriptedDevice::key(kCmdReadDataPage, kPageDepthParams), false,                   StartStep::DepthParams,                  fw::Status::Timeout},
      {ScriptedDevice::key(kCmdInitStreams),                                    false,                  StartStep::InitStreams, fw::Status::Timeout},
      {ScriptedDevice::key(kCmdSetStreaming),                                    true,                 StartStep::StartStream, fw::Status::BadData },
  };
  for (const Case& c : cases) {
    ScriptedDevice dev;
    if (c.wrong_completion) dev.wrong_completion[c.key] = true;
    else dev.timeouts[c.key] = 3;
    CommandChannel ch(dev, CommandPolicy{10, 3});
    Buffers b;
    StartupInfo info;
    EXPECT_EQ(runStartup(ch, b.p0.data(), b.p0.size(), b.scratch.data(), b.scratch.size(), info), c.status);
    EXPECT_EQ(info.failed, c.step) << startStepName(c.step);
    EXPECT_EQ(info.failed_status, c.status);
    int tries = 0;
    for (uint32_t k : dev.seen) tries += k == c.key;
    EXPECT_EQ(tries, 3) << startStepName(c.step);  // exactly the budget, then it stops
  }
  EXPECT_STREQ(startStepName(StartStep::P0Tables), "read P0 tables");
}

TEST(Kinect2Commands, DisconnectIsNotRetried) {
  ScriptedDevice dev;
  dev.unplugged = true;
  CommandChannel ch(dev, CommandPolicy{10, 5});
  Buffers b;
  StartupInfo info;
  EXPECT_EQ(runStartup(ch, b.p0.data(), b.p0.size(), b.scratch.data(), b.scratch.size(), info),
            fw::Status::Disconnected);
  EXPECT_EQ(info.failed, StartStep::FirmwareVersion);
  EXPECT_EQ(ch.counters().attempts, 1u);
}

namespace {

// A request of the link set-up as the scripted pipe saw it: an alternate setting as (0x01, 0x0B, alt, interface),
// what it sends on the wire.
struct Req {
  uint8_t type, request;
  uint16_t value, index;
  bool operator==(const Req& o) const {
    return type == o.type && request == o.request && value == o.value && index == o.index;
  }
};
std::ostream& operator<<(std::ostream& os, const Req& r) {
  return os << "{" << int{r.type} << ", " << int{r.request} << ", " << r.value << ", " << r.index << "}";
}
constexpr Req kIsoch{0x00, 0x31, 40, 0}, kSel{0x00, 0x30, 0, 0}, kIdle{0x01, 0x0B, 0, 1}, kU1{0x00, 0x03, 48, 0},
    kU2{0x00, 0x03, 49, 0}, kSuspend{0x01, 0x03, 0, 0x0300}, kResume{0x01, 0x03, 0, 0x0000};

// The default control pipe: records each request; faults per request: timeouts, stalls (IoError), a
// disconnect.
class ScriptedControl final : public ControlPipe {
 public:
  std::vector<Req> seen;
  std::vector<std::vector<uint8_t>> data;  // each request's data stage
  std::vector<std::pair<Req, int>> timeouts, stalls;
  bool unplugged = false;
  void timeoutOn(const Req& r, int n) { timeouts.emplace_back(r, n); }
  void stallOn(const Req& r, int n) { stalls.emplace_back(r, n); }
  uint32_t timeout_ms = 0;

  fw::Status controlOut(uint8_t type, uint8_t request, uint16_t value, uint16_t index, const uint8_t* d,
                        uint16_t length, uint32_t t) override {
    timeout_ms = t;
    data.emplace_back(d, d + length);
    return answer({type, request, value, index});
  }
  fw::Status setAltSetting(uint8_t i, uint8_t alt) override {
    data.emplace_back();
    return answer({0x01, kRequestSetInterface, alt, i});
  }

 private:
  static bool take(std::vector<std::pair<Req, int>>& v, const Req& r) {
    for (auto& [q, n] : v) {
      if (q == r && n > 0) {
        --n;
        return true;
      }
    }
    return false;
  }
  fw::Status answer(const Req& r) {
    seen.push_back(r);
    if (unplugged) return fw::Status::Disconnected;
    if (take(timeouts, r)) return fw::Status::Timeout;
    if (take(stalls, r)) return fw::Status::IoError;
    return fw::Status::Ok;
  }
};

}  // namespace

TEST(Kinect2Link, SettingsInOrderWithTheirValues) {
  ScriptedControl pipe;
  LinkResult r;
  ASSERT_EQ(runLinkSetup(pipe, CommandPolicy{250, 3}, 1, 0, r), fw::Status::Ok);
  // Isochronous delay 40 ns, the exit latencies, the depth interface idle, U1 (48) and U2 (49) enabled to the
  // device, the video function (interface 0) suspended with low-power suspend and remote wake.
  EXPECT_EQ(pipe.seen, (std::vector<Req>{kIsoch, kSel, kIdle, kU1, kU2, kSuspend}));
  // SET_SEL's data stage: U1 system exit latency 85 us, U1 path 0, U2 system 85 us (16 bits), U2 path 0.
  ASSERT_EQ(pipe.data.size(), 6u);
  EXPECT_EQ(pipe.data[1], (std::vector<uint8_t>{85, 0, 85, 0, 0, 0}));
  for (size_t i = 0; i < pipe.data.size(); ++i) {
    if (i != 1) {
      EXPECT_TRUE(pipe.data[i].empty()) << i;
    }
  }
  EXPECT_EQ(pipe.timeout_ms, 250u);
  EXPECT_EQ(r.failed, StartStep::None);
  EXPECT_EQ(r.attempts, 6u);
  EXPECT_EQ(r.timeouts, 0u);
  EXPECT_EQ(r.refused, 0u);
  // Resumed before the commands, and suspended again on the way out.
  ASSERT_EQ(setFunctionSuspended(pipe, CommandPolicy{250, 3}, false, r), fw::Status::Ok);
  ASSERT_EQ(setFunctionSuspended(pipe, CommandPolicy{250, 1}, true, r), fw::Status::Ok);
  EXPECT_EQ(pipe.seen.back(), kSuspend);
  EXPECT_EQ(pipe.seen[pipe.seen.size() - 2], kResume);
  EXPECT_EQ(r.attempts, 8u);
}

TEST(Kinect2Link, TimeoutsAndStallsWithinTheBudgetAreRetried) {
  ScriptedControl pipe;
  pipe.timeoutOn(kIsoch, 2);
  pipe.stallOn(kU1, 1);
  pipe.stallOn(kSuspend, 1);
  LinkResult r;
  ASSERT_EQ(runLinkSetup(pipe, CommandPolicy{10, 3}, 1, 0, r), fw::Status::Ok);
  EXPECT_EQ(r.attempts, 10u);
  EXPECT_EQ(r.timeouts, 2u);
  EXPECT_EQ(pipe.seen, (std::vector<Req>{kIsoch, kIsoch, kIsoch, kSel, kIdle, kU1, kU1, kU2, kSuspend, kSuspend}));
  // The resume's timeouts are retried the same way.
  pipe.timeoutOn(kResume, 2);
  ASSERT_EQ(setFunctionSuspended(pipe, CommandPolicy{10, 3}, false, r), fw::Status::Ok);
  EXPECT_EQ(r.timeouts, 4u);
}

TEST(Kinect2Link, ARefusedSelIsCountedAndTheSetUpGoesOn) {
  ScriptedControl pipe;
  pipe.stallOn(kSel, 5);
  LinkResult r;
  ASSERT_EQ(runLinkSetup(pipe, CommandPolicy{10, 3}, 1, 0, r), fw::Status::Ok);
  EXPECT_EQ(r.refused, 1u);  // not retried: the device keeps its own exit latencies
  EXPECT_EQ(pipe.seen, (std::vector<Req>{kIsoch, kSel, kIdle, kU1, kU2, kSuspend}));
  // A SET_SEL that times out is retried, and names itself when it outlasts the budget.
  ScriptedControl slow;
  slow.timeoutOn(kSel, 3);
  EXPECT_EQ(runLinkSetup(slow, CommandPolicy{10, 3}, 1, 0, r), fw::Status::Timeout);
  EXPECT_EQ(r.failed, StartStep::SetSel);
  EXPECT_EQ(slow.seen, (std::vector<Req>{kIsoch, kSel, kSel, kSel}));
}

TEST(Kinect2Link, AStepOutlastingItsBudgetNamesItselfAndStops) {
  struct Case {
    Req req;
    bool stall;
    StartStep step;
    fw::Status status;
    std::size_t requests;  // requests sent in all before it gave up
  };
  const Case cases[] = {
      {kIsoch,   false, StartStep::IsochDelay,      fw::Status::Timeout, 3},
      {kIdle,    true,  StartStep::DepthIdle,       fw::Status::IoError, 5},
      {kU1,      false, StartStep::U1Enable,        fw::Status::Timeout, 6},
      {kU2,      true,  StartStep::U2Enable,        fw::Status::IoError, 7},
      {kSuspend, false, StartStep::FunctionSuspend, fw::Status::Timeout, 8},
  };
  for (const Case& c : cases) {
    ScriptedControl pipe;
    if (c.stall) {
      pipe.stallOn(c.req, 3);
    } else {
      pipe.timeoutOn(c.req, 3);
    }
    LinkResult r;
    EXPECT_EQ(runLinkSetup(pipe, CommandPolicy{10, 3}, 1, 0, r), c.status) << startStepName(c.step);
    EXPECT_EQ(r.failed, c.step) << startStepName(c.step);
    EXPECT_EQ(r.failed_status, c.status);
    EXPECT_EQ(pipe.seen.size(), c.requests) << startStepName(c.step);
    EXPECT_EQ(pipe.seen.back(), c.req) << "a later step was sent after " << startStepName(c.step);
  }
  ScriptedControl pipe;
  pipe.timeoutOn(kResume, 3);
  LinkResult r;
  EXPECT_EQ(setFunctionSuspended(pipe, CommandPolicy{10, 3}, false, r), fw::Status::Timeout);
  EXPECT_EQ(r.failed, StartStep::FunctionResume);
  EXPECT_STREQ(startStepName(StartStep::U2Enable), "enable U2 link state");
  EXPECT_STREQ(startStepName(StartStep::SetSel), "set U1/U2 exit latencies");
  EXPECT_STREQ(startStepName(StartStep::FunctionSuspend), "suspend the video function");
  EXPECT_STREQ(startStepName(StartStep::FunctionResume), "resume the video function");
}

TEST(Kinect2Link, DisconnectIsNotRetried) {
  ScriptedControl pipe;
  pipe.unplugged = true;
  LinkResult r;
  EXPECT_EQ(runLinkSetup(pipe, CommandPolicy{10, 5}, 1, 0, r), fw::Status::Disconnected);
  EXPECT_EQ(r.failed, StartStep::IsochDelay);
  EXPECT_EQ(r.attempts, 1u);
}
