// Why the firmware is starting (firmware/config/start_cause): the run-state record across runs and boots,
// and the hardware watchdogs' boot status as sysfs reports it.
#include "firmware/config/start_cause.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace {

using fw::config::PreviousRun;

struct Dirs {
  std::string root, state, sysfs, boot;
  Dirs() {
    char tmpl[] = "/tmp/start-cause-XXXXXX";
    root = mkdtemp(tmpl);
    state = root + "/state";
    sysfs = root + "/watchdog";
    boot = root + "/boot_id";
    mkdir(state.c_str(), 0755);
    mkdir(sysfs.c_str(), 0755);
    setBoot("11111111-aaaa");
  }
  ~Dirs() { (void)!std::system(("rm -rf '" + root + "'").c_str()); }
  void setBoot(const char* id) const { write(boot, std::string(id) + "\n"); }
  void addWatchdog(const char* name, const char* bootstatus, const char* identity) const {
    const std::string d = sysfs + "/" + name;
    mkdir(d.c_str(), 0755);
    write(d + "/bootstatus", std::string(bootstatus) + "\n");
    write(d + "/identity", std::string(identity) + "\n");
  }
  static void write(const std::string& path, const std::string& text) {
    FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_NE(f, nullptr) << path;
    std::fputs(text.c_str(), f);
    std::fclose(f);
  }
  fw::config::StartCausePaths paths() const { return {sysfs.c_str(), boot.c_str()}; }
};

TEST(StartCause, FirstStartThenACleanStopThenAnUncleanEnd) {
  Dirs d;
  fw::config::StartCause c;
  ASSERT_EQ(fw::config::recordStart(d.state.c_str(), 100, c, d.paths()), fw::Status::Ok);
  EXPECT_EQ(c.previous, PreviousRun::None);
  EXPECT_NE(std::strstr(c.text, "first start"), nullptr) << c.text;

  // The run ends cleanly: the next start says so.
  ASSERT_EQ(fw::config::recordCleanStop(d.state.c_str()), fw::Status::Ok);
  ASSERT_EQ(fw::config::recordStart(d.state.c_str(), 200, c, d.paths()), fw::Status::Ok);
  EXPECT_EQ(c.previous, PreviousRun::Clean);
  EXPECT_NE(std::strstr(c.text, "clean stop"), nullptr) << c.text;

  // pid 200 is killed (no clean stop) and restarted on the same boot.
  ASSERT_EQ(fw::config::recordStart(d.state.c_str(), 300, c, d.paths()), fw::Status::Ok);
  EXPECT_EQ(c.previous, PreviousRun::Unclean);
  EXPECT_EQ(c.previous_pid, 200u);
  EXPECT_NE(std::strstr(c.text, "pid 200, this boot) ended without a clean stop"), nullptr) << c.text;
  EXPECT_FALSE(c.watchdog_reset);
}

TEST(StartCause, ABootThatEndedWhileRunningAndTheHardwareWatchdogsWord) {
  Dirs d;
  d.addWatchdog("watchdog0", "0", "softdog");
  d.addWatchdog("watchdog1", "32", "i6300ESB timer");  // WDIOF_CARDRESET
  fw::config::StartCause c;
  ASSERT_EQ(fw::config::recordStart(d.state.c_str(), 100, c, d.paths()), fw::Status::Ok);
  EXPECT_TRUE(c.watchdog_reset);
  EXPECT_STREQ(c.watchdog, "watchdog1 i6300ESB timer");
  d.setBoot("22222222-bbbb");  // the board was reset while pid 100 ran
  ASSERT_EQ(fw::config::recordStart(d.state.c_str(), 101, c, d.paths()), fw::Status::Ok);
  EXPECT_EQ(c.previous, PreviousRun::UncleanBoot);
  EXPECT_NE(std::strstr(c.text, "previous boot ended while the firmware ran"), nullptr) << c.text;
  EXPECT_NE(std::strstr(c.text, "reports a watchdog reset"), nullptr) << c.text;
}

TEST(StartCause, ACutRecordIsAnUncleanEndAndNoStateDirectoryWritesNothing) {
  Dirs d;
  Dirs::write(d.state + "/run-state", "runn");
  fw::config::StartCause c;
  ASSERT_EQ(fw::config::recordStart(d.state.c_str(), 5, c, d.paths()), fw::Status::Ok);
  EXPECT_EQ(c.previous, PreviousRun::Unclean);
  ASSERT_EQ(fw::config::recordStart(nullptr, 6, c, d.paths()), fw::Status::Ok);
  EXPECT_EQ(c.previous, PreviousRun::None);
  EXPECT_NE(std::strstr(c.text, "no state directory"), nullptr) << c.text;
  // A state directory that cannot be written: IoError, the cause still read.
  fw::config::StartCause c2;
  EXPECT_EQ(fw::config::recordStart((d.root + "/missing").c_str(), 7, c2, d.paths()), fw::Status::IoError);
  EXPECT_NE(std::strstr(c2.text, "start cause:"), nullptr);
}

}  // namespace
