// drv::lnx::SystemdNotifier against a datagram socket the test binds and names in NOTIFY_SOCKET, the way
// systemd receives a Type=notify service's messages; WATCHDOG_USEC / WATCHDOG_PID as systemd sets them.
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "drivers/linux/systemd_notifier.hpp"
#include "rt_pipeline/health/supervisor.hpp"
#include "tests/rt_pipeline/health/alloc_counter.hpp"

namespace {

using drv::lnx::SystemdNotifier;

class NotifySocket : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/backreach-notify-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    path_ = dir_ + "/notify";
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    ASSERT_GE(fd_, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path_.c_str());
    ASSERT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0) << std::strerror(errno);
    timeval tv{1, 0};  // a missing message fails the test after 1 s instead of hanging it
    ASSERT_EQ(setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv), 0);
    setenv("NOTIFY_SOCKET", path_.c_str(), 1);
    setenv("WATCHDOG_USEC", "3000000", 1);
    unsetenv("WATCHDOG_PID");
  }
  void TearDown() override {
    unsetenv("NOTIFY_SOCKET");
    unsetenv("WATCHDOG_USEC");
    unsetenv("WATCHDOG_PID");
    if (fd_ >= 0) close(fd_);
    unlink(path_.c_str());
    rmdir(dir_.c_str());
  }
  //! The next datagram, exactly as received ("" on timeout).
  std::string next() {
    char buf[512];
    const ssize_t n = recv(fd_, buf, sizeof buf, 0);
    return n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string();
  }
  //! True when no datagram is waiting.
  bool empty() {
    char buf[8];
    return recv(fd_, buf, sizeof buf, MSG_DONTWAIT | MSG_PEEK) < 0;
  }
  std::string dir_, path_;
  int fd_ = -1;
};

TEST_F(NotifySocket, SendsTheExactProtocolMessages) {
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  EXPECT_TRUE(n.active());
  EXPECT_EQ(n.watchdogIntervalNs(), 3'000'000'000);
  EXPECT_EQ(n.ready(), fw::Status::Ok);
  EXPECT_EQ(next(), "READY=1");
  EXPECT_EQ(n.status("ok: 5 threads alive"), fw::Status::Ok);
  EXPECT_EQ(next(), "STATUS=ok: 5 threads alive");
  EXPECT_EQ(n.watchdog(), fw::Status::Ok);
  EXPECT_EQ(next(), "WATCHDOG=1");
  EXPECT_EQ(n.stopping(), fw::Status::Ok);
  EXPECT_EQ(next(), "STOPPING=1");
  EXPECT_TRUE(empty());
  EXPECT_EQ(n.sent(), 4u);
  EXPECT_EQ(n.errors(), 0u);
}

TEST_F(NotifySocket, StatusTextIsBoundedAndSingleLine) {
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  const std::string long_text(300, 'x');
  EXPECT_EQ(n.status(long_text.c_str()), fw::Status::Ok);
  EXPECT_EQ(next(), "STATUS=" + std::string(SystemdNotifier::kMaxStatusChars, 'x'));
  // A newline would start a second assignment (here a forged WATCHDOG=1): the text ends before it.
  EXPECT_EQ(n.status("fault\nWATCHDOG=1"), fw::Status::Ok);
  EXPECT_EQ(next(), "STATUS=fault");
  EXPECT_EQ(n.status(nullptr), fw::Status::InvalidArg);
  EXPECT_TRUE(empty());
}

TEST_F(NotifySocket, AbstractSocketNamesWork) {
  const int afd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(afd, 0);
  char name[64];
  std::snprintf(name, sizeof name, "backreach-notify-%d", static_cast<int>(getpid()));
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path + 1, name, std::strlen(name));  // leading NUL: the abstract namespace
  const socklen_t len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + std::strlen(name));
  ASSERT_EQ(bind(afd, reinterpret_cast<sockaddr*>(&a), len), 0) << std::strerror(errno);
  const std::string env = std::string("@") + name;
  setenv("NOTIFY_SOCKET", env.c_str(), 1);
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  EXPECT_EQ(n.watchdog(), fw::Status::Ok);
  char buf[64];
  const ssize_t got = recv(afd, buf, sizeof buf, MSG_DONTWAIT);
  close(afd);
  ASSERT_EQ(got, 10);
  EXPECT_EQ(std::string(buf, 10), "WATCHDOG=1");
}

TEST_F(NotifySocket, WatchdogIntervalHonoursWatchdogPid) {
  SystemdNotifier mine;
  setenv("WATCHDOG_PID", std::to_string(getpid()).c_str(), 1);
  ASSERT_EQ(mine.init(), fw::Status::Ok);
  EXPECT_EQ(mine.watchdogIntervalNs(), 3'000'000'000);
  SystemdNotifier other;  // the interval is meant for another process (e.g. the parent)
  setenv("WATCHDOG_PID", std::to_string(getpid() + 1).c_str(), 1);
  ASSERT_EQ(other.init(), fw::Status::Ok);
  EXPECT_EQ(other.watchdogIntervalNs(), 0);
  SystemdNotifier none;
  unsetenv("WATCHDOG_PID");
  unsetenv("WATCHDOG_USEC");
  ASSERT_EQ(none.init(), fw::Status::Ok);
  EXPECT_EQ(none.watchdogIntervalNs(), 0);
}

TEST_F(NotifySocket, MalformedWatchdogUsecIsAnErrorNotACrash) {
  for (const char* bad : {"soon", "-5", "12abc", ""}) {
    setenv("WATCHDOG_USEC", bad, 1);
    SystemdNotifier n;
    const fw::Status s = n.init();
    if (bad[0] == '\0') {
      EXPECT_EQ(n.watchdogIntervalNs(), 0) << "empty";
      continue;
    }
    EXPECT_EQ(s, fw::Status::BadData) << bad;
    EXPECT_EQ(n.watchdogIntervalNs(), 0) << bad;
    EXPECT_EQ(n.errors(), 1u) << bad;
    EXPECT_EQ(n.watchdog(), fw::Status::Ok);  // the socket itself still works
    EXPECT_EQ(next(), "WATCHDOG=1");
  }
}

TEST_F(NotifySocket, WithoutNotifySocketMessagesAreCountedNoOps) {
  unsetenv("NOTIFY_SOCKET");
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  EXPECT_FALSE(n.active());
  EXPECT_EQ(n.ready(), fw::Status::Ok);
  EXPECT_EQ(n.watchdog(), fw::Status::Ok);
  EXPECT_EQ(n.unsent(), 2u);
  EXPECT_EQ(n.sent(), 0u);
  EXPECT_TRUE(empty());
}

TEST_F(NotifySocket, AVanishedServiceManagerIsReportedAndCounted) {
  const std::string gone = dir_ + "/nobody";
  setenv("NOTIFY_SOCKET", gone.c_str(), 1);
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  EXPECT_EQ(n.watchdog(), fw::Status::Disconnected);  // ENOENT / ECONNREFUSED
  EXPECT_EQ(n.errors(), 1u);
  EXPECT_NE(n.lastErrno(), 0);
  setenv("NOTIFY_SOCKET", "relative/path", 1);  // not absolute and not abstract: rejected by libsystemd
  SystemdNotifier bad;
  ASSERT_EQ(bad.init(), fw::Status::Ok);
  EXPECT_NE(bad.watchdog(), fw::Status::Ok);
  EXPECT_EQ(bad.errors(), 1u);
}

TEST_F(NotifySocket, SupervisorDrivesTheRealProtocol) {
  setenv("WATCHDOG_USEC", "1000000", 1);  // WatchdogSec=1
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  rt::health::Supervisor s;
  const rt::health::ThreadId exec = s.registerThread("executive", 90'000'000, 500'000'000).value();
  const rt::health::ThreadId io = s.registerThread("tof_io", 200'000'000, 600'000'000).value();
  ASSERT_EQ(s.setNotifier(n), fw::Status::Ok);
  ASSERT_EQ(s.start(0), fw::Status::Ok);
  EXPECT_EQ(next(), "STATUS=starting: 2 threads supervised");
  const int64_t frame = cfg::kFramePeriodNs;
  int64_t t = 0;
  for (int i = 0; i < 100; ++i, t += frame) {  // 4.5 s: WATCHDOG=1 every 0.5 s
    s.beat(exec, t);
    s.beat(io, t);
    s.check(t);
  }
  EXPECT_EQ(next(), "STATUS=ok: 2 threads alive");
  EXPECT_EQ(next(), "READY=1");
  uint32_t kicks = 0;
  std::string m;
  while (!empty()) {
    m = next();
    EXPECT_EQ(m, "WATCHDOG=1");
    ++kicks;
  }
  EXPECT_EQ(kicks, 9u);  // at 0, 0.54, 1.08, ... 4.32 s: every 12th check
  // tof_io hangs: one STATUS= line, then silence on the socket.
  s.hangThread(io);
  for (int i = 0; i < 100; ++i, t += frame) {
    s.beat(exec, t);
    s.beat(io, t);
    s.check(t);
  }
  uint32_t after = 0;
  std::string fault;
  while (!empty()) {
    m = next();
    if (m.rfind("STATUS=", 0) == 0) fault = m;
    after += m == "WATCHDOG=1";
  }
  EXPECT_EQ(fault.rfind("STATUS=fault: tof_io silent", 0), 0u) << fault;
  EXPECT_LE(after, 2u);  // only kicks before the 600 ms fatal threshold passed
  s.shutdown();
  EXPECT_EQ(next(), "STATUS=stopping");
  EXPECT_EQ(next(), "STOPPING=1");
}

TEST_F(NotifySocket, SdNotifyMakesNoHeapAllocation) {
  SystemdNotifier n;
  ASSERT_EQ(n.init(), fw::Status::Ok);
  ASSERT_EQ(n.watchdog(), fw::Status::Ok);  // first call outside the window (lazy libc state)
  char buf[256];
  ASSERT_GT(recv(fd_, buf, sizeof buf, 0), 0);
  // The socket is drained as systemd would drain it: a full receive queue blocks sd_notify's send.
  uint32_t received = 0;
  health_test::armAllocCounter();
  for (int i = 0; i < 50; ++i) {
    (void)n.watchdog();
    (void)n.status("degraded: render late 240 ms (1 late)");
    received += recv(fd_, buf, sizeof buf, 0) > 0;
    received += recv(fd_, buf, sizeof buf, 0) > 0;
  }
  const uint64_t allocs = health_test::disarmAllocCounter();
  EXPECT_EQ(n.sent(), 101u);
  EXPECT_EQ(received, 100u);
  EXPECT_EQ(allocs, 0u) << "sd_notify allocated " << allocs << " times in 100 messages";
}

}  // namespace
