// The Linux watchdog and GPIO drivers, and the supervisor driving them, against /dev/watchdog and a
// gpiochip emulated with umockdev: the real open/ioctl/write calls of the drivers and of libgpiod 1.6 are
// answered by an ioctl handler in this process (umockdev_testbed_attach_ioctl), the way a kernel driver
// would answer them. Needs umockdev's preload library (umockdev-wrapper on the host; LD_PRELOAD of the
// arm64 build under qemu): without it every test reports SKIPPED with the reason, before touching any
// device node, so a machine's real /dev/watchdog is never opened.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <linux/gpio.h>
#include <linux/watchdog.h>
#include <sys/ioctl.h>
#include <unistd.h>
#include <umockdev.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <mutex>
#include <string>
#include <vector>

#include "drivers/linux/errno_status.hpp"
#include "drivers/linux/gpiod_line.hpp"
#include "drivers/linux/linux_watchdog.hpp"
#include "rt_pipeline/health/supervisor.hpp"

namespace {

constexpr int kHandles = 4;

//! The emulated hardware: what a kernel watchdog driver and a gpiochip driver would hold.
struct Hardware {
  std::mutex m;
  std::atomic<int64_t> now_ns{0};  // the test's fake time, to stamp device events
  // watchdog
  int wd_max_timeout = 8;  // the SoC watchdog's limit: larger requests are clamped
  int wd_timeout = 60;
  int wd_boot_flags = 0;
  bool wd_bootstatus_supported = true;
  int wd_settimeout_errno = 0;
  int wd_keepalive_errno = 0;
  std::vector<int> wd_requests;
  std::vector<int64_t> wd_keepalive_ns;
  std::string wd_written;
  // gpiochip
  unsigned chip_lines = 8;
  struct LineRequest {
    unsigned offset;
    uint32_t flags;
    std::string consumer;
    int initial;
  };
  std::vector<LineRequest> requests;  // index = handle node
  std::vector<std::vector<std::pair<int64_t, int>>> values =
      std::vector<std::vector<std::pair<int64_t, int>>>(kHandles);
  int set_errno = 0;
  int chip_info_errno = 0;
  std::vector<int> handle_fds;
};

int handleIndex(const char* devnode) {
  const char* p = std::strstr(devnode, "gpiohandle");
  return p ? std::atoi(p + 10) : -1;
}

gboolean onIoctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer user) {
  Hardware& hw = *static_cast<Hardware*>(user);
  std::lock_guard<std::mutex> lock(hw.m);
  const unsigned long req = umockdev_ioctl_client_get_request(client);
  const char* dev = umockdev_ioctl_client_get_devnode(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  auto resolve = [&](size_t n) -> UMockdevIoctlData* { return umockdev_ioctl_data_resolve(arg, 0, n, nullptr); };
  auto done = [&](UMockdevIoctlData* d, long res, int err) {
    umockdev_ioctl_client_complete(client, res, err);
    if (d) g_object_unref(d);
    return TRUE;
  };
  if (std::strstr(dev, "watchdog")) {
    switch (req) {
      case WDIOC_GETBOOTSTATUS: {
        if (!hw.wd_bootstatus_supported) return done(nullptr, -1, ENOTTY);
        UMockdevIoctlData* d = resolve(sizeof(int));
        std::memcpy(d->data, &hw.wd_boot_flags, sizeof(int));
        return done(d, 0, 0);
      }
      case WDIOC_SETTIMEOUT: {
        if (hw.wd_settimeout_errno) return done(nullptr, -1, hw.wd_settimeout_errno);
        UMockdevIoctlData* d = resolve(sizeof(int));
        int t;
        std::memcpy(&t, d->data, sizeof t);
        hw.wd_requests.push_back(t);
        if (t < 1) return done(d, -1, EINVAL);
        hw.wd_timeout = t > hw.wd_max_timeout ? hw.wd_max_timeout : t;
        std::memcpy(d->data, &hw.wd_timeout, sizeof(int));  // the kernel writes back what it set
        return done(d, 0, 0);
      }
      case WDIOC_GETTIMEOUT: {
        UMockdevIoctlData* d = resolve(sizeof(int));
        std::memcpy(d->data, &hw.wd_timeout, sizeof(int));
        return done(d, 0, 0);
      }
      case WDIOC_KEEPALIVE:
        if (hw.wd_keepalive_errno) return done(nullptr, -1, hw.wd_keepalive_errno);
        hw.wd_keepalive_ns.push_back(hw.now_ns.load());
        return done(nullptr, 0, 0);
      default: return done(nullptr, -1, ENOTTY);
    }
  }
  const int h = handleIndex(dev);
  if (h >= 0) {
    if (req != GPIOHANDLE_SET_LINE_VALUES_IOCTL) return done(nullptr, -1, ENOTTY);
    if (hw.set_errno) return done(nullptr, -1, hw.set_errno);
    UMockdevIoctlData* d = resolve(sizeof(gpiohandle_data));
    gpiohandle_data v;
    std::memcpy(&v, d->data, sizeof v);
    hw.values[static_cast<size_t>(h)].emplace_back(hw.now_ns.load(), v.values[0]);
    return done(d, 0, 0);
  }
  switch (req) {  // the gpiochip itself
    case GPIO_GET_CHIPINFO_IOCTL: {
      if (hw.chip_info_errno) return done(nullptr, -1, hw.chip_info_errno);
      UMockdevIoctlData* d = resolve(sizeof(gpiochip_info));
      gpiochip_info info{};
      std::snprintf(info.name, sizeof info.name, "gpiochip0");
      std::snprintf(info.label, sizeof info.label, "backreach-board");
      info.lines = hw.chip_lines;
      std::memcpy(d->data, &info, sizeof info);
      return done(d, 0, 0);
    }
    case GPIO_GET_LINEINFO_IOCTL: {
      UMockdevIoctlData* d = resolve(sizeof(gpioline_info));
      gpioline_info li;
      std::memcpy(&li, d->data, sizeof li);
      if (li.line_offset >= hw.chip_lines) return done(d, -1, EINVAL);
      const unsigned off = li.line_offset;
      std::memset(&li, 0, sizeof li);
      li.line_offset = off;
      std::snprintf(li.name, sizeof li.name, "line%u", off);
      for (const Hardware::LineRequest& r : hw.requests) {
        if (r.offset == off) {
          li.flags = GPIOLINE_FLAG_KERNEL | GPIOLINE_FLAG_IS_OUT;
          std::snprintf(li.consumer, sizeof li.consumer, "%s", r.consumer.c_str());
        }
      }
      std::memcpy(d->data, &li, sizeof li);
      return done(d, 0, 0);
    }
    case GPIO_GET_LINEHANDLE_IOCTL: {
      UMockdevIoctlData* d = resolve(sizeof(gpiohandle_request));
      gpiohandle_request hr;
      std::memcpy(&hr, d->data, sizeof hr);
      if (hr.lines != 1 || hr.lineoffsets[0] >= hw.chip_lines) return done(d, -1, EINVAL);
      for (const Hardware::LineRequest& r : hw.requests) {
        if (r.offset == hr.lineoffsets[0]) return done(d, -1, EBUSY);
      }
      if (hw.requests.size() >= hw.handle_fds.size()) return done(d, -1, ENOMEM);
      hw.requests.push_back({hr.lineoffsets[0], hr.flags, hr.consumer_label, hr.default_values[0]});
      hr.fd = hw.handle_fds[hw.requests.size() - 1];  // an emulated line-handle node opened by the test
      std::memcpy(d->data, &hr, sizeof hr);
      return done(d, 0, 0);
    }
    default: return done(nullptr, -1, ENOTTY);
  }
}

gboolean onWrite(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer user) {
  Hardware& hw = *static_cast<Hardware*>(user);
  std::lock_guard<std::mutex> lock(hw.m);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  if (std::strstr(umockdev_ioctl_client_get_devnode(client), "watchdog")) {
    hw.wd_written.append(reinterpret_cast<const char*>(arg->data), static_cast<size_t>(arg->data_len));
  }
  umockdev_ioctl_client_complete(client, arg->data_len, 0);
  return TRUE;
}

class Emulated : public ::testing::Test {
 protected:
  void SetUp() override {
    const char* preload = std::getenv("LD_PRELOAD");
    if (preload == nullptr || std::strstr(preload, "libumockdev-preload") == nullptr) {
      GTEST_SKIP() << "SKIPPED: umockdev's preload library is not loaded (run under umockdev-wrapper, or set "
                      "LD_PRELOAD to the target's libumockdev-preload.so.0); no device node was touched (LD_PRELOAD="
                   << (preload ? preload : "unset") << ")";
    }
    tb_ = umockdev_testbed_new();
    handler_ = umockdev_ioctl_base_new();
    g_signal_connect(handler_, "handle-ioctl", G_CALLBACK(onIoctl), &hw_);
    g_signal_connect(handler_, "handle-write", G_CALLBACK(onWrite), &hw_);
    GError* err = nullptr;
    ASSERT_TRUE(umockdev_testbed_attach_ioctl(tb_, "/dev/watchdog", handler_, &err));
    ASSERT_TRUE(umockdev_testbed_attach_ioctl(tb_, "/dev/gpiochip0", handler_, &err));
    for (int i = 0; i < kHandles; ++i) {
      const std::string node = "/dev/gpiohandle" + std::to_string(i);
      ASSERT_TRUE(umockdev_testbed_attach_ioctl(tb_, node.c_str(), handler_, &err));
    }
    ASSERT_TRUE(umockdev_testbed_add_from_string(tb_,
                                                 "P: /devices/virtual/watchdog/watchdog\nN: watchdog\n"
                                                 "E: SUBSYSTEM=misc\nE: DEVNAME=/dev/watchdog\nA: dev=10:130\\n\n",
                                                 &err));
    ASSERT_TRUE(umockdev_testbed_add_from_string(tb_,
                                                 "P: /devices/platform/backreach-gpio/gpiochip0\nN: gpiochip0\n"
                                                 "E: SUBSYSTEM=gpio\nE: DEVNAME=/dev/gpiochip0\nA: dev=254:0\\n\n",
                                                 &err));
    for (int i = 0; i < kHandles; ++i) {
      const std::string s = "P: /devices/platform/backreach-gpio/gpiohandle" + std::to_string(i) + "\nN: gpiohandle" +
                            std::to_string(i) + "\nE: SUBSYSTEM=gpio\nA: dev=254:" + std::to_string(16 + i) + "\\n\n";
      ASSERT_TRUE(umockdev_testbed_add_from_string(tb_, s.c_str(), &err));
    }
    // The preload is in effect only if the testbed's /sys is what this process sees.
    if (access("/sys/devices/platform/backreach-gpio/gpiochip0/dev", F_OK) != 0) {
      GTEST_SKIP() << "SKIPPED: umockdev's preload library did not take effect (the testbed's /sys is not "
                      "visible); no device node was touched";
    }
    for (int i = 0; i < kHandles; ++i) {
      const std::string node = "/dev/gpiohandle" + std::to_string(i);
      const int fd = open(node.c_str(), O_RDWR | O_CLOEXEC);
      ASSERT_GE(fd, 0) << node;
      hw_.handle_fds.push_back(fd);
    }
    active_ = true;
  }
  void TearDown() override {
    if (handler_) g_object_unref(handler_);
    if (tb_) g_object_unref(tb_);
  }
  Hardware hw_;
  UMockdevTestbed* tb_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  bool active_ = false;
};

TEST_F(Emulated, WatchdogReportsAWatchdogCausedReboot) {
  hw_.wd_boot_flags = WDIOF_CARDRESET;
  drv::lnx::LinuxWatchdog wd;
  ASSERT_EQ(wd.open("/dev/watchdog"), fw::Status::Ok);
  const fw::Result<hal::WatchdogBootStatus> b = wd.bootStatus();
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(b.value().watchdog_reset);
  EXPECT_FALSE(b.value().overheat);
  EXPECT_EQ(b.value().raw_flags, static_cast<uint32_t>(WDIOF_CARDRESET));
  rt::health::Supervisor s;
  ASSERT_EQ(s.addWatchdog(wd, 5), fw::Status::Ok);
  EXPECT_TRUE(s.previousBootWasWatchdogReset());
}

TEST_F(Emulated, WatchdogCleanBootAndOtherCauses) {
  hw_.wd_boot_flags = WDIOF_OVERHEAT | WDIOF_POWERUNDER;
  drv::lnx::LinuxWatchdog wd;
  ASSERT_EQ(wd.open(), fw::Status::Ok);
  ASSERT_TRUE(wd.bootStatus().ok());
  EXPECT_FALSE(wd.bootStatus().value().watchdog_reset);
  EXPECT_TRUE(wd.bootStatus().value().overheat);
  EXPECT_TRUE(wd.bootStatus().value().power_fault);
}

TEST_F(Emulated, WatchdogWithoutBootStatusStillWorks) {
  hw_.wd_bootstatus_supported = false;
  drv::lnx::LinuxWatchdog wd;
  ASSERT_EQ(wd.open(), fw::Status::Ok);
  EXPECT_EQ(wd.bootStatus().status(), fw::Status::Unsupported);
  EXPECT_EQ(wd.keepalive(), fw::Status::Ok);
  EXPECT_EQ(hw_.wd_keepalive_ns.size(), 1u);
}

TEST_F(Emulated, WatchdogTimeoutIsTheOneGranted) {
  drv::lnx::LinuxWatchdog wd;
  ASSERT_EQ(wd.open(), fw::Status::Ok);
  const fw::Result<uint32_t> g = wd.setTimeout(10);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g.value(), 8u);  // clamped by the hardware
  ASSERT_EQ(hw_.wd_requests.size(), 1u);
  EXPECT_EQ(hw_.wd_requests[0], 10);
  EXPECT_EQ(wd.getTimeout().value(), 8u);
  EXPECT_EQ(wd.setTimeout(4).value(), 4u);
  EXPECT_EQ(wd.setTimeout(0).status(), fw::Status::InvalidArg);  // refused before any ioctl
  EXPECT_EQ(hw_.wd_requests.size(), 2u);
  rt::health::Supervisor s;
  ASSERT_EQ(s.addWatchdog(wd, 30), fw::Status::Ok);
  EXPECT_EQ(s.supervisionWindowNs(), 8'000'000'000);
}

TEST_F(Emulated, WatchdogKeepaliveAndMagicClose) {
  drv::lnx::LinuxWatchdog wd;
  ASSERT_EQ(wd.open(), fw::Status::Ok);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(wd.keepalive(), fw::Status::Ok);
  EXPECT_EQ(hw_.wd_keepalive_ns.size(), 3u);
  EXPECT_EQ(hw_.wd_written, "");
  EXPECT_EQ(wd.magicClose(), fw::Status::Ok);
  EXPECT_EQ(hw_.wd_written, "V");
  EXPECT_FALSE(wd.isOpen());
  EXPECT_EQ(wd.keepalive(), fw::Status::NotReady);
  EXPECT_EQ(wd.magicClose(), fw::Status::NotReady);
  EXPECT_EQ(wd.errors(), 0u);
}

TEST_F(Emulated, WatchdogDestructorDoesNotDisarm) {
  {
    drv::lnx::LinuxWatchdog wd;
    ASSERT_EQ(wd.open(), fw::Status::Ok);
    EXPECT_EQ(wd.keepalive(), fw::Status::Ok);
  }  // a crash or an unclean exit: no magic character
  EXPECT_EQ(hw_.wd_written, "");
}

TEST_F(Emulated, WatchdogErrorsAreMappedAndCounted) {
  drv::lnx::LinuxWatchdog missing;
  EXPECT_EQ(missing.open("/dev/watchdog7"), fw::Status::Disconnected);  // ENOENT
  EXPECT_EQ(missing.errors(), 1u);
  EXPECT_EQ(missing.lastErrno(), ENOENT);
  EXPECT_EQ(missing.keepalive(), fw::Status::NotReady);
  drv::lnx::LinuxWatchdog wd;
  ASSERT_EQ(wd.open(), fw::Status::Ok);
  EXPECT_EQ(wd.open(), fw::Status::Busy);
  hw_.wd_keepalive_errno = EIO;
  EXPECT_EQ(wd.keepalive(), fw::Status::IoError);
  hw_.wd_settimeout_errno = EOPNOTSUPP;
  EXPECT_EQ(wd.setTimeout(5).status(), fw::Status::Unsupported);
  EXPECT_EQ(wd.errors(), 2u);
  EXPECT_EQ(wd.lastErrno(), EOPNOTSUPP);
  // A fixed-timeout watchdog: the supervisor falls back to the timeout in force.
  rt::health::Supervisor s;
  ASSERT_EQ(s.addWatchdog(wd, 5), fw::Status::Ok);
  EXPECT_EQ(s.supervisionWindowNs(), 60'000'000'000);
}

TEST_F(Emulated, GpioLineIsRequestedAsAnOutputAndDriven) {
  drv::lnx::GpiodLine line;
  ASSERT_EQ(line.open("/dev/gpiochip0", 5, "backreach-wdi", true), fw::Status::Ok) << line.lastErrno();
  ASSERT_EQ(hw_.requests.size(), 1u);
  EXPECT_EQ(hw_.requests[0].offset, 5u);
  EXPECT_EQ(hw_.requests[0].consumer, "backreach-wdi");
  EXPECT_TRUE(hw_.requests[0].flags & GPIOHANDLE_REQUEST_OUTPUT);
  EXPECT_FALSE(hw_.requests[0].flags & GPIOHANDLE_REQUEST_ACTIVE_LOW);
  EXPECT_EQ(hw_.requests[0].initial, 1);
  EXPECT_STREQ(line.name(), "/dev/gpiochip0:5");
  for (bool v : {false, true, false}) EXPECT_EQ(line.set(v), fw::Status::Ok);
  ASSERT_EQ(hw_.values[0].size(), 3u);
  EXPECT_EQ(hw_.values[0][0].second, 0);
  EXPECT_EQ(hw_.values[0][1].second, 1);
  EXPECT_EQ(hw_.values[0][2].second, 0);
  EXPECT_FALSE(line.active());
  EXPECT_EQ(line.errors(), 0u);
}

TEST_F(Emulated, GpioActiveLowLineIsFlaggedForTheKernel) {
  drv::lnx::GpiodLine led;
  ASSERT_EQ(led.open("/dev/gpiochip0", 2, "backreach-led", false, true), fw::Status::Ok);
  ASSERT_EQ(hw_.requests.size(), 1u);
  EXPECT_TRUE(hw_.requests[0].flags & GPIOHANDLE_REQUEST_ACTIVE_LOW);
  EXPECT_EQ(hw_.requests[0].initial, 0);  // logical levels: the kernel inverts them
  EXPECT_EQ(led.set(true), fw::Status::Ok);
  EXPECT_EQ(hw_.values[0].back().second, 1);
}

TEST_F(Emulated, GpioFaultsAreMappedAndCounted) {
  drv::lnx::GpiodLine out_of_range;
  EXPECT_EQ(out_of_range.open("/dev/gpiochip0", 8, "x", false), fw::Status::InvalidArg);  // 8 lines: 0..7
  EXPECT_FALSE(out_of_range.isOpen());
  drv::lnx::GpiodLine nochip;
  EXPECT_NE(nochip.open("/dev/gpiochip9", 1, "x", false), fw::Status::Ok);
  EXPECT_EQ(nochip.errors(), 1u);
  EXPECT_EQ(nochip.set(true), fw::Status::NotReady);
  drv::lnx::GpiodLine a, b;
  ASSERT_EQ(a.open("/dev/gpiochip0", 1, "a", false), fw::Status::Ok);
  EXPECT_EQ(b.open("/dev/gpiochip0", 1, "b", false), fw::Status::Busy);  // already requested
  EXPECT_EQ(b.lastErrno(), EBUSY);
  hw_.set_errno = EIO;
  EXPECT_EQ(a.set(true), fw::Status::IoError);
  EXPECT_FALSE(a.active());
  EXPECT_EQ(a.errors(), 1u);
  hw_.set_errno = 0;
  EXPECT_EQ(a.set(true), fw::Status::Ok);
  hw_.chip_info_errno = EIO;
  drv::lnx::GpiodLine broken;
  EXPECT_EQ(broken.open("/dev/gpiochip0", 3, "x", false), fw::Status::IoError);
}

TEST_F(Emulated, HungThreadStopsKeepaliveAndHeartbeatOnTheDevices) {
  drv::lnx::LinuxWatchdog wd;
  drv::lnx::GpiodLine wdi, led;
  ASSERT_EQ(wd.open(), fw::Status::Ok);
  ASSERT_EQ(wdi.open("/dev/gpiochip0", 4, "backreach-wdi", false), fw::Status::Ok);
  ASSERT_EQ(led.open("/dev/gpiochip0", 6, "backreach-led", false), fw::Status::Ok);
  rt::health::Supervisor s;
  using namespace rt::health;
  std::vector<ThreadId> ids;
  for (const ThreadThresholds& th : {kExecutiveThread, kTofIoThread, kCamIoThread, kRenderThread, kLoggerThread}) {
    ids.push_back(s.registerThread(th).value());
  }
  ASSERT_EQ(s.addWatchdog(wd, 10), fw::Status::Ok);  // granted 8 s
  ASSERT_EQ(s.setHeartbeatLine(wdi), fw::Status::Ok);
  ASSERT_EQ(s.setStatusLed(led), fw::Status::Ok);
  const int64_t frame = cfg::kFramePeriodNs;
  int64_t t = 0;
  ASSERT_EQ(s.start(t), fw::Status::Ok);
  auto run = [&](int frames) {
    for (int i = 0; i < frames; ++i, t += frame) {
      hw_.now_ns.store(t);
      for (ThreadId id : ids) s.beat(id, t);
      s.check(t);
    }
  };
  run(400);  // 18 s healthy
  EXPECT_EQ(s.state(), State::Ok);
  EXPECT_EQ(hw_.wd_keepalive_ns.size(), 5u);  // every 4 s: 0, 4.005, 8.01, 12.015, 16.02
  EXPECT_EQ(hw_.values[0].size(), 400u);      // heartbeat line: every check
  const int64_t hang_at = t;
  s.hangThread(ids[2]);  // cam_io
  run(400);
  EXPECT_EQ(s.state(), State::Fault);
  const int64_t last_keepalive = hw_.wd_keepalive_ns.back();
  const int64_t last_toggle = hw_.values[0].back().first;
  EXPECT_LE(last_keepalive, hang_at + kCamIoThread.fatal_ns);
  EXPECT_LE(last_toggle, hang_at + kCamIoThread.fatal_ns);
  EXPECT_GT(last_toggle, hang_at + kCamIoThread.fatal_ns - 2 * frame);  // toggled until the fault
  // The LED blinks the fault pattern on the line: many writes after the fault, none before it since Ok.
  uint32_t led_writes_after = 0;
  for (const auto& w : hw_.values[1]) led_writes_after += w.first > hang_at + kCamIoThread.fatal_ns;
  EXPECT_GT(led_writes_after, 40u);
  s.shutdown();
  EXPECT_EQ(hw_.wd_written, "V");
  EXPECT_EQ(hw_.values[1].back().second, 0);  // LED off
}

TEST(ErrnoStatus, MapsTheDriverErrors) {
  using drv::lnx::statusFromErrno;
  EXPECT_EQ(statusFromErrno(0), fw::Status::Ok);
  EXPECT_EQ(statusFromErrno(ENOENT), fw::Status::Disconnected);
  EXPECT_EQ(statusFromErrno(ENODEV), fw::Status::Disconnected);
  EXPECT_EQ(statusFromErrno(ECONNREFUSED), fw::Status::Disconnected);
  EXPECT_EQ(statusFromErrno(EBUSY), fw::Status::Busy);
  EXPECT_EQ(statusFromErrno(EINVAL), fw::Status::InvalidArg);
  EXPECT_EQ(statusFromErrno(EAGAIN), fw::Status::NotReady);
  EXPECT_EQ(statusFromErrno(ETIMEDOUT), fw::Status::Timeout);
  EXPECT_EQ(statusFromErrno(ENOTTY), fw::Status::Unsupported);
  EXPECT_EQ(statusFromErrno(EOPNOTSUPP), fw::Status::Unsupported);
  EXPECT_EQ(statusFromErrno(ENOMEM), fw::Status::NoSpace);
  EXPECT_EQ(statusFromErrno(EIO), fw::Status::IoError);
  EXPECT_EQ(statusFromErrno(EACCES), fw::Status::IoError);
}

}  // namespace
