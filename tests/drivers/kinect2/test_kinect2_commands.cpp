// Kinect v2 command transactions and the start-up sequence against a scripted device on the bulk pipe:
// the encoding, the answers parsed, each step's retry budget (a timeout recovered within it, one that
// outlasts it naming the step), a wrong completion, a disconnect not retried; the USB 3 link settings on
// the control pipe, in their order and with their values, under the same policy.
#include <gtest/gtest.h>

#include <cstring>
#include <map>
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

// The default control pipe: records each request as (request, value) or (alt setting: 0x100 | alt); faults
// per request: timeouts, stalls (IoError), a disconnect.
class ScriptedControl final : public ControlPipe {
 public:
  std::vector<std::pair<uint32_t, uint16_t>> seen;
  std::map<uint32_t, int> timeouts, stalls;
  bool unplugged = false;
  uint8_t interface = 0xff;
  uint8_t request_type = 0xff;
  uint32_t timeout_ms = 0;

  fw::Status controlOut(uint8_t type, uint8_t request, uint16_t value, uint16_t index, uint32_t t) override {
    request_type = type;
    timeout_ms = t;
    EXPECT_EQ(index, 0);
    return answer(request, value);
  }
  fw::Status setAltSetting(uint8_t i, uint8_t alt) override {
    interface = i;
    return answer(0x100, alt);
  }

 private:
  fw::Status answer(uint32_t key, uint16_t value) {
    seen.emplace_back(key, value);
    if (unplugged) return fw::Status::Disconnected;
    if (timeouts[key] > 0) {
      --timeouts[key];
      return fw::Status::Timeout;
    }
    if (stalls[key] > 0) {
      --stalls[key];
      return fw::Status::IoError;
    }
    return fw::Status::Ok;
  }
};

}  // namespace

TEST(Kinect2Link, SettingsInOrderWithTheirValues) {
  ScriptedControl pipe;
  LinkResult r;
  ASSERT_EQ(runLinkSetup(pipe, CommandPolicy{250, 3}, 1, 0, r), fw::Status::Ok);
  // Isochronous delay 40 ns (request 0x31), the depth interface idle, then U1 (48) and U2 (49) enabled.
  const std::vector<std::pair<uint32_t, uint16_t>> order = {
      {0x31,  40},
      {0x100, 0 },
      {0x03,  48},
      {0x03,  49}
  };
  EXPECT_EQ(pipe.seen, order);
  EXPECT_EQ(pipe.interface, 1);
  EXPECT_EQ(pipe.request_type, 0x00);  // standard request to the device
  EXPECT_EQ(pipe.timeout_ms, 250u);
  EXPECT_EQ(r.failed, StartStep::None);
  EXPECT_EQ(r.attempts, 4u);
  EXPECT_EQ(r.timeouts, 0u);
}

TEST(Kinect2Link, TimeoutsAndStallsWithinTheBudgetAreRetried) {
  ScriptedControl pipe;
  pipe.timeouts[0x31] = 2;
  pipe.stalls[0x03] = 1;  // the first SET_FEATURE (U1)
  LinkResult r;
  ASSERT_EQ(runLinkSetup(pipe, CommandPolicy{10, 3}, 1, 0, r), fw::Status::Ok);
  EXPECT_EQ(r.attempts, 7u);
  EXPECT_EQ(r.timeouts, 2u);
  ASSERT_EQ(pipe.seen.size(), 7u);
  EXPECT_EQ(pipe.seen[4], (std::pair<uint32_t, uint16_t>{0x03, 48}));  // U1 again after its stall
  EXPECT_EQ(pipe.seen[6], (std::pair<uint32_t, uint16_t>{0x03, 49}));
}

TEST(Kinect2Link, AStepOutlastingItsBudgetNamesItselfAndStops) {
  struct Case {
    uint32_t key;
    bool stall;
    StartStep step;
    fw::Status status;
    std::size_t requests;  // requests sent in all before it gave up
  };
  const Case cases[] = {
      {0x31,  false, StartStep::IsochDelay, fw::Status::Timeout, 3},
      {0x100, true,  StartStep::DepthIdle,  fw::Status::IoError, 4},
      {0x03,  false, StartStep::U1Enable,   fw::Status::Timeout, 5},
  };
  for (const Case& c : cases) {
    ScriptedControl pipe;
    (c.stall ? pipe.stalls : pipe.timeouts)[c.key] = 3;
    LinkResult r;
    EXPECT_EQ(runLinkSetup(pipe, CommandPolicy{10, 3}, 1, 0, r), c.status) << startStepName(c.step);
    EXPECT_EQ(r.failed, c.step) << startStepName(c.step);
    EXPECT_EQ(r.failed_status, c.status);
    EXPECT_EQ(pipe.seen.size(), c.requests) << startStepName(c.step);
  }
  // U2 alone: U1 passes (one SET_FEATURE), then U2's three attempts.
  LinkResult r;
  class U2Fails final : public ControlPipe {
   public:
    int u2 = 0;
    fw::Status controlOut(uint8_t, uint8_t request, uint16_t value, uint16_t, uint32_t) override {
      if (request == kRequestSetFeature && value == kFeatureU2Enable) {
        ++u2;
        return fw::Status::Timeout;
      }
      return fw::Status::Ok;
    }
    fw::Status setAltSetting(uint8_t, uint8_t) override { return fw::Status::Ok; }
  } u2;
  EXPECT_EQ(runLinkSetup(u2, CommandPolicy{10, 3}, 1, 0, r), fw::Status::Timeout);
  EXPECT_EQ(r.failed, StartStep::U2Enable);
  EXPECT_EQ(u2.u2, 3);
  EXPECT_STREQ(startStepName(StartStep::U2Enable), "enable U2 link state");
}

TEST(Kinect2Link, DisconnectIsNotRetried) {
  ScriptedControl pipe;
  pipe.unplugged = true;
  LinkResult r;
  EXPECT_EQ(runLinkSetup(pipe, CommandPolicy{10, 5}, 1, 0, r), fw::Status::Disconnected);
  EXPECT_EQ(r.failed, StartStep::IsochDelay);
  EXPECT_EQ(r.attempts, 1u);
}
