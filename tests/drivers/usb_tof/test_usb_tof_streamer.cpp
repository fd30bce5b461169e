// The USB ToF driver's state machine (TofStreamer) against a scripted UsbLink and a manual clock: connect and
// configure, serial selection, capped exponential backoff, unplug and reconnect, stall -> reset -> reopen,
// hotplug arrival, control-request failures, bounded shutdown, and no heap allocation while streaming.
#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "tests/reserved_frame.hpp"
#include "drivers/posix/posix_clock.hpp"
#include "drivers/usb_tof/tof_streamer.hpp"
#include "tests/alloc_counter/alloc_counter.hpp"

namespace {

namespace dp = drv::usbtof;
constexpr int64_t kMs = 1'000'000;

// One emulated device behind the seam: what it answers and what it was asked, in order.
struct FakeDevice {
  hal::TofDeviceInfo info{};
  bool present = true;
  bool stall_integration = false;  // answers SetIntegrationTime with a STALL
};

class FakeLink : public dp::UsbLink {
 public:
  explicit FakeLink(drv::ManualClock& clock) : clock_(clock) {
    frame_ = testutil::reservedFrame();
    for (uint32_t i = 0; i < cfg::kTofPixels; ++i) frame_->z[i] = 0.5f + float(i % 7) * 0.01f;
    const uint32_t n = dp::payloadBytes(dp::kPlanesAll, 200, 200);
    wire_.resize(dp::kHeaderSize + n);
    (void)dp::encodePayload(*frame_, dp::kPlanesAll, wire_.data() + dp::kHeaderSize, n);
    payload_crc_ = dp::crc32Update(0, wire_.data() + dp::kHeaderSize, n);
  }

  std::vector<FakeDevice> devices;
  std::vector<std::string> calls;  // "open 0", "in 1", "out 2=800", "start", "pump", "stop", "reset", "close"
  bool streaming = false;
  bool produce = true;  // while streaming, each pump delivers one frame
  bool arrival = false;
  uint32_t seq = 0;
  int open_index = -1;

  fw::Status open(uint16_t vid, uint16_t pid, uint32_t index) override {
    calls.push_back("open " + std::to_string(index));
    if (vid != dp::kDefaultVid || pid != dp::kDefaultPid) return fw::Status::NotReady;
    uint32_t seen = 0;
    for (size_t i = 0; i < devices.size(); ++i) {
      if (!devices[i].present) continue;
      if (seen++ == index) {
        open_index = static_cast<int>(i);
        return fw::Status::Ok;
      }
    }
    return fw::Status::NotReady;
  }
  fw::Status controlIn(uint8_t request, uint16_t, uint8_t* data, uint16_t len, uint16_t& got, uint32_t) override {
    calls.push_back("in " + std::to_string(request));
    if (!dev()) return fw::Status::Disconnected;
    if (request != static_cast<uint8_t>(dp::Request::GetInfo) || len < dp::kInfoSize) return fw::Status::InvalidArg;
    dp::encodeInfo(dev()->info, data);
    got = dp::kInfoSize;
    return fw::Status::Ok;
  }
  fw::Status controlOut(uint8_t request, uint16_t value, uint32_t) override {
    calls.push_back("out " + std::to_string(request) + "=" + std::to_string(value));
    if (!dev()) return fw::Status::Disconnected;
    if (request == static_cast<uint8_t>(dp::Request::SetIntegrationTime) && dev()->stall_integration)
      return fw::Status::InvalidArg;
    if (request == static_cast<uint8_t>(dp::Request::Start)) seq = 0;
    return fw::Status::Ok;
  }
  fw::Status startStreaming(dp::ChunkSink& sink) override {
    calls.push_back("start");
    sink_ = &sink;
    streaming = true;
    return fw::Status::Ok;
  }
  fw::Status pump(uint32_t timeout_ms) override {
    clock_.advanceNs(int64_t{timeout_ms} * kMs);
    if (!dev()) return fw::Status::Disconnected;
    if (streaming && produce) {
      dp::FrameHeader h;
      h.sequence = seq++;
      h.timestamp_us = uint64_t{h.sequence} * 45'000;
      h.width = 200;
      h.height = 200;
      h.planes = dp::kPlanesAll;
      h.payload_length = static_cast<uint32_t>(wire_.size() - dp::kHeaderSize);
      h.payload_crc = payload_crc_;
      dp::encodeHeader(h, wire_.data());
      for (size_t pos = 0; pos < wire_.size(); pos += 65536) {
        const size_t n = std::min<size_t>(65536, wire_.size() - pos);
        sink_->onChunk(wire_.data() + pos, n, n < 65536);
      }
    }
    return fw::Status::Ok;
  }
  fw::Status stopStreaming(uint32_t bound_ms) override {
    calls.push_back("stop " + std::to_string(bound_ms));
    streaming = false;
    return fw::Status::Ok;
  }
  fw::Status resetDevice() override {
    calls.push_back("reset");
    return dev() ? fw::Status::Ok : fw::Status::Disconnected;
  }
  void close() override {
    calls.push_back("close");
    open_index = -1;
    streaming = false;
  }
  bool takeArrival() override {
    const bool a = arrival;
    arrival = false;
    return a;
  }

  size_t countCalls(const std::string& prefix) const {
    size_t n = 0;
    for (const auto& c : calls) n += c.rfind(prefix, 0) == 0;
    return n;
  }

 private:
  FakeDevice* dev() {
    if (open_index < 0 || !devices[static_cast<size_t>(open_index)].present) return nullptr;
    return &devices[static_cast<size_t>(open_index)];
  }
  drv::ManualClock& clock_;
  dp::ChunkSink* sink_ = nullptr;
  std::unique_ptr<hal::TofFrame> frame_;
  std::vector<uint8_t> wire_;
  uint32_t payload_crc_ = 0;
};

FakeDevice device(const char* serial) {
  FakeDevice d;
  std::strcpy(d.info.serial, serial);
  std::strcpy(d.info.firmware, "1.0");
  d.info.width = 200;
  d.info.height = 200;
  d.info.intrinsics = {180, 180, 100, 100};
  return d;
}

dp::StreamerConfig config() {
  dp::StreamerConfig c;
  c.integration_us = 800;
  c.modulation_100khz = 200;
  c.frame_period_ms = 30;
  c.stall_timeout_ns = 300 * kMs;
  c.backoff_initial_ns = 50 * kMs;
  c.backoff_max_ns = 800 * kMs;
  c.pump_timeout_ms = 10;
  return c;
}

// Steps until `pred` or `max_steps`.
template <typename P>
int stepUntil(dp::TofStreamer& s, P pred, int max_steps = 10000) {
  for (int i = 0; i < max_steps; ++i) {
    if (pred()) return i;
    s.step();
  }
  return -1;
}

TEST(UsbTofStreamer, ConnectReadsInfoConfiguresStartsAndFramesReachTheConsumer) {
  drv::ManualClock clock(1'000 * kMs);
  FakeLink link(clock);
  link.devices.push_back(device("A1"));
  dp::TofStreamer s(link, clock, config());
  ASSERT_EQ(s.start(), fw::Status::Ok);
  EXPECT_EQ(s.state(), dp::LinkState::Streaming);
  const std::vector<std::string> want = {"open 0", "in 1", "out 2=800", "out 3=200", "out 4=30", "out 5=0", "start"};
  EXPECT_EQ(link.calls, want);
  EXPECT_STREQ(s.info().serial, "A1");
  auto f = testutil::reservedFrame();
  EXPECT_EQ(s.poll(*f), fw::Status::NotReady);
  s.step();
  ASSERT_EQ(s.poll(*f), fw::Status::Ok);
  EXPECT_EQ(f->seq, 0u);
  EXPECT_FLOAT_EQ(f->intrinsics.fx, 180.f);
  EXPECT_FLOAT_EQ(f->z[8], 0.51f);
  const int64_t t0 = f->t_capture_ns;
  EXPECT_EQ(t0, clock.nowNs());                 // the first frame anchors the sensor clock to the monotonic clock
  EXPECT_EQ(s.poll(*f), fw::Status::NotReady);  // nothing new
  s.step();
  s.step();
  ASSERT_EQ(s.poll(*f), fw::Status::Ok);  // the newest only
  EXPECT_EQ(f->seq, 2u);
  // Later frames keep the sensor's spacing (45 ms per frame here), not the host's arrival times (10 ms).
  EXPECT_EQ(f->t_capture_ns - t0, 90 * kMs);
  EXPECT_EQ(s.counters().snapshot().frames, 3u);
}

TEST(UsbTofStreamer, SerialSelectsAmongSeveralMatchingDevices) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("OTHER"));
  link.devices.push_back(device("MINE"));
  dp::StreamerConfig c = config();
  std::strcpy(c.serial, "MINE");
  dp::TofStreamer s(link, clock, c);
  ASSERT_EQ(s.start(), fw::Status::Ok);
  EXPECT_STREQ(s.info().serial, "MINE");
  EXPECT_EQ(link.countCalls("open"), 2u);
  EXPECT_EQ(link.countCalls("close"), 1u);  // the other camera was let go
  // No device with that serial at all: not found, backoff.
  FakeLink link2(clock);
  link2.devices.push_back(device("OTHER"));
  dp::TofStreamer s2(link2, clock, c);
  EXPECT_EQ(s2.start(), fw::Status::NotReady);
  EXPECT_EQ(s2.state(), dp::LinkState::Backoff);
  EXPECT_EQ(s2.counters().snapshot().open_failures, 1u);
}

TEST(UsbTofStreamer, ADeviceWithALargerModeThanReservedIsRefused) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("BIG"));
  link.devices.back().info.width = 320;  // the frames were reserved for 200x200
  link.devices.back().info.height = 240;
  dp::TofStreamer s(link, clock, config());
  EXPECT_EQ(s.start(), fw::Status::Unsupported);
  EXPECT_EQ(s.state(), dp::LinkState::Backoff);
  EXPECT_EQ(s.counters().snapshot().open_failures, 1u);
  EXPECT_EQ(link.countCalls("start"), 0u) << "never streamed";
  // Reserved for the larger mode, the same device streams.
  dp::StreamerConfig c = config();
  c.max_width = 320;
  c.max_height = 240;
  FakeLink link2(clock);
  link2.devices.push_back(device("BIG"));
  link2.devices.back().info.width = 320;
  link2.devices.back().info.height = 240;
  dp::TofStreamer s2(link2, clock, c);
  EXPECT_EQ(s2.start(), fw::Status::Ok);
  EXPECT_EQ(s2.info().width, 320);
  c.max_width = 0;
  EXPECT_EQ(dp::validateConfig(c), fw::Status::InvalidArg);
  c.max_width = 1281;
  c.max_height = 721;
  EXPECT_EQ(dp::validateConfig(c), fw::Status::InvalidArg) << "above cfg::kMaxFramePixels";
}

TEST(UsbTofStreamer, AbsentDeviceIsRetriedWithCappedExponentialBackoff) {
  drv::ManualClock clock(0);
  FakeLink link(clock);
  dp::TofStreamer s(link, clock, config());
  EXPECT_EQ(s.start(), fw::Status::NotReady);
  std::vector<int64_t> gaps;
  int64_t last_attempt = 0;
  size_t opens = link.countCalls("open");
  for (int i = 0; i < 20000 && gaps.size() < 7; ++i) {
    s.step();
    if (link.countCalls("open") != opens) {
      opens = link.countCalls("open");
      gaps.push_back(clock.nowNs() - last_attempt);
      last_attempt = clock.nowNs();
    }
  }
  // 50, 100, 200, 400, 800, 800, 800 ms (each attempt is due exactly then; sleeping never overshoots it).
  const std::vector<int64_t> want = {50 * kMs, 100 * kMs, 200 * kMs, 400 * kMs, 800 * kMs, 800 * kMs, 800 * kMs};
  EXPECT_EQ(gaps, want);
  EXPECT_EQ(s.counters().snapshot().open_failures, 8u);
  EXPECT_EQ(s.counters().snapshot().reconnects, 0u);  // never connected: the first connect is not a reconnect
  link.devices.push_back(device("A1"));
  ASSERT_GE(stepUntil(s, [&] { return s.state() == dp::LinkState::Streaming; }), 0);
  EXPECT_EQ(s.counters().snapshot().reconnects, 0u);
  EXPECT_EQ(s.currentBackoffNs(), 50 * kMs);  // reset by the success
}

TEST(UsbTofStreamer, UnplugIsCountedPollSaysDisconnectedAndReplugReconnects) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("A1"));
  dp::TofStreamer s(link, clock, config());
  ASSERT_EQ(s.start(), fw::Status::Ok);
  auto f = testutil::reservedFrame();
  s.step();
  ASSERT_EQ(s.poll(*f), fw::Status::Ok);
  link.devices[0].present = false;
  s.step();
  EXPECT_EQ(s.state(), dp::LinkState::Backoff);
  EXPECT_EQ(s.counters().snapshot().disconnects, 1u);
  EXPECT_EQ(s.poll(*f), fw::Status::Disconnected);
  EXPECT_EQ(link.countCalls("out 6"), 0u);  // no Stop request to a device that is gone
  // Away for a while: several failed attempts.
  for (int i = 0; i < 100; ++i) s.step();
  EXPECT_GE(s.counters().snapshot().open_failures, 2u);
  link.devices[0].present = true;
  ASSERT_GE(stepUntil(s, [&] { return s.state() == dp::LinkState::Streaming; }), 0);
  EXPECT_EQ(s.counters().snapshot().reconnects, 1u);
  EXPECT_EQ(s.counters().snapshot().found_by_backoff, 1u);  // no hotplug here: the timer found it
  EXPECT_EQ(s.counters().snapshot().found_by_hotplug, 0u);
  s.step();
  ASSERT_EQ(s.poll(*f), fw::Status::Ok);
  EXPECT_EQ(f->seq, 0u);  // the device restarted its numbering; not counted as stale
  EXPECT_EQ(s.counters().snapshot().seq_stale, 0u);
}

TEST(UsbTofStreamer, StallResetsTheDeviceThenReopensAtOnce) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("A1"));
  dp::TofStreamer s(link, clock, config());
  ASSERT_EQ(s.start(), fw::Status::Ok);
  s.step();
  link.produce = false;  // the device keeps the link but sends nothing
  const int steps = stepUntil(s, [&] { return s.counters().snapshot().stalls > 0; });
  ASSERT_GE(steps, 0);
  // Declared after the stall timeout (300 ms of 10 ms pumps), not before.
  EXPECT_GE(steps, 30);
  EXPECT_LE(steps, 32);
  EXPECT_EQ(link.countCalls("reset"), 1u);
  EXPECT_EQ(s.state(), dp::LinkState::Connecting);
  link.produce = true;
  s.step();
  EXPECT_EQ(s.state(), dp::LinkState::Streaming);
  EXPECT_EQ(s.counters().snapshot().reconnects, 1u);
  s.step();
  auto f = testutil::reservedFrame();
  EXPECT_EQ(s.poll(*f), fw::Status::Ok);
}

TEST(UsbTofStreamer, HotplugArrivalCutsTheBackoffShort) {
  drv::ManualClock clock(0);
  FakeLink link(clock);
  dp::StreamerConfig c = config();
  c.backoff_initial_ns = 5'000 * kMs;
  c.backoff_max_ns = 5'000 * kMs;
  dp::TofStreamer s(link, clock, c);
  EXPECT_EQ(s.start(), fw::Status::NotReady);
  for (int i = 0; i < 10; ++i) s.step();  // 100 ms into a 5 s wait
  EXPECT_EQ(link.countCalls("open"), 1u);
  link.devices.push_back(device("A1"));
  link.arrival = true;
  s.step();
  EXPECT_EQ(s.state(), dp::LinkState::Streaming);
  EXPECT_LT(clock.nowNs(), 1'000 * kMs);
  EXPECT_EQ(s.counters().snapshot().hotplug_arrivals, 1u);
}

TEST(UsbTofStreamer, RefusedConfigurationIsAFailedAttemptAndTheDeviceIsReleased) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("A1"));
  link.devices[0].stall_integration = true;
  dp::TofStreamer s(link, clock, config());
  EXPECT_EQ(s.start(), fw::Status::InvalidArg);
  EXPECT_EQ(s.state(), dp::LinkState::Backoff);
  EXPECT_EQ(link.countCalls("close"), 1u);
  EXPECT_EQ(link.countCalls("start"), 0u);
  EXPECT_EQ(s.counters().snapshot().open_failures, 1u);
}

TEST(UsbTofStreamer, ShutdownCancelsWithItsBoundStopsAndCloses) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("A1"));
  dp::StreamerConfig c = config();
  c.cancel_bound_ms = 123;
  dp::TofStreamer s(link, clock, c);
  ASSERT_EQ(s.start(), fw::Status::Ok);
  s.step();
  link.calls.clear();
  s.shutdown();
  const std::vector<std::string> want = {"stop 123", "out 6=0", "close"};
  EXPECT_EQ(link.calls, want);
  EXPECT_EQ(s.state(), dp::LinkState::Stopped);
  auto f = testutil::reservedFrame();
  (void)s.poll(*f);  // the frame from before the shutdown may still be taken once
  EXPECT_EQ(s.poll(*f), fw::Status::NotReady);
}

TEST(UsbTofStreamer, ConfigOutsideTheProtocolLimitsIsRefused) {
  EXPECT_EQ(dp::validateConfig(config()), fw::Status::Ok);
  auto bad = [](auto mutate) {
    dp::StreamerConfig c = config();
    mutate(c);
    return dp::validateConfig(c);
  };
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { c.integration_us = 49; }), fw::Status::InvalidArg);
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { c.integration_us = 4001; }), fw::Status::InvalidArg);
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { c.modulation_100khz = 401; }), fw::Status::InvalidArg);
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { c.frame_period_ms = 9; }), fw::Status::InvalidArg);
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { c.stall_timeout_ns = 0; }), fw::Status::InvalidArg);
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { c.backoff_max_ns = c.backoff_initial_ns - 1; }), fw::Status::InvalidArg);
  EXPECT_EQ(bad([](dp::StreamerConfig& c) { std::memset(c.serial, 'x', sizeof c.serial); }), fw::Status::InvalidArg);
}

TEST(UsbTofStreamer, StreamingAndPollingMakeNoHeapAllocation) {
  drv::ManualClock clock;
  FakeLink link(clock);
  link.devices.push_back(device("A1"));
  dp::TofStreamer s(link, clock, config());
  ASSERT_EQ(s.start(), fw::Status::Ok);
  auto f = testutil::reservedFrame();
  s.step();
  (void)s.poll(*f);
  uint32_t got = 0;
  alloc_counter::arm();
  for (int i = 0; i < 40; ++i) {
    s.step();
    got += s.poll(*f) == fw::Status::Ok;
  }
  alloc_counter::disarm();
  EXPECT_EQ(got, 40u);
  EXPECT_EQ(alloc_counter::count(), 0u);
  // The instrument itself sees allocations (volatile: the pair must not be optimised away).
  alloc_counter::arm();
  void* volatile p = std::malloc(16);
  alloc_counter::disarm();
  std::free(p);
  EXPECT_EQ(alloc_counter::count(), 1u);
}

}  // namespace
