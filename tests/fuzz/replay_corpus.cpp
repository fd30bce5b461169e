// Every fuzz target's checked-in corpus (seeds and every reproducer found, tests/fuzz/corpus/TARGET/) run
// through the target's entry point in the normal build, on the host and on arm64 under qemu: a regression
// test of each input, and of each property the target checks (fuzz_target.hpp).
#include <dirent.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_target.hpp"

int fuzzPcd(const uint8_t* data, size_t size);
int fuzzImage(const uint8_t* data, size_t size);
int fuzzLzf(const uint8_t* data, size_t size);
int fuzzRecording(const uint8_t* data, size_t size);
int fuzzMissLog(const uint8_t* data, size_t size);
int fuzzConfig(const uint8_t* data, size_t size);
int fuzzUsbTof(const uint8_t* data, size_t size);
int fuzzKinect2(const uint8_t* data, size_t size);

namespace {

std::string g_current;  // the input being replayed, for the failure message

}  // namespace

void fuzzPropertyFailed(const char* file, int line, const char* what) {
  ADD_FAILURE_AT(file, line) << "property broken: " << what << " (input " << g_current << ")";
}

namespace {

using Entry = int (*)(const uint8_t*, size_t);

std::vector<uint8_t> readAll(const std::string& path) {
  std::vector<uint8_t> out;
  if (FILE* f = std::fopen(path.c_str(), "rb")) {
    uint8_t b[8192];
    size_t n;
    while ((n = std::fread(b, 1, sizeof b, f)) > 0) out.insert(out.end(), b, b + n);
    std::fclose(f);
  }
  return out;
}

// Runs `entry` on every file of corpus/`target` (at least `min_files`); returns how many.
size_t replay(const char* target, Entry entry, size_t min_files) {
  const std::string dir = std::string(BACKREACH_FUZZ_CORPUS) + "/" + target + "/";
  std::vector<std::string> files;
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* e = readdir(d))
      if (e->d_name[0] != '.') files.push_back(dir + e->d_name);
    closedir(d);
  }
  std::sort(files.begin(), files.end());
  EXPECT_GE(files.size(), min_files) << "the corpus " << dir;
  for (const std::string& f : files) {
    g_current = f;
    const std::vector<uint8_t> bytes = readAll(f);
    // An empty vector's data() may be null: pass a valid pointer, as libFuzzer does.
    static const uint8_t kNone = 0;
    EXPECT_EQ(entry(bytes.empty() ? &kNone : bytes.data(), bytes.size()), 0) << f;
  }
  std::printf("%s: %zu inputs replayed\n", target, files.size());
  return files.size();
}

}  // namespace

TEST(FuzzCorpus, Pcd) { replay("pcd", fuzzPcd, 3); }
TEST(FuzzCorpus, Image) { replay("image", fuzzImage, 2); }
TEST(FuzzCorpus, Lzf) { replay("lzf", fuzzLzf, 2); }
TEST(FuzzCorpus, Recording) { replay("recording", fuzzRecording, 2); }
TEST(FuzzCorpus, MissLog) { replay("misslog", fuzzMissLog, 2); }
TEST(FuzzCorpus, Config) { replay("config", fuzzConfig, 10); }
TEST(FuzzCorpus, UsbTof) { replay("usb_tof", fuzzUsbTof, 2); }
TEST(FuzzCorpus, Kinect2) { replay("kinect2", fuzzKinect2, 3); }
