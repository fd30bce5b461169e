#include "drivers/uvc_depth/uvc_sysfs.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace drv::uvc {
namespace {

// Reads a one-line sysfs attribute without its newline; false when absent.
bool readAttr(const char* path, char* out, size_t cap) {
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const ssize_t n = ::read(fd, out, cap - 1);
  ::close(fd);
  if (n < 0) return false;
  size_t len = static_cast<size_t>(n);
  while (len > 0 && (out[len - 1] == '\n' || out[len - 1] == ' ')) --len;
  out[len] = '\0';
  return true;
}

bool readHex16(const char* path, uint16_t* v) {
  char buf[16];
  if (!readAttr(path, buf, sizeof buf)) return false;
  char* end = nullptr;
  const unsigned long x = std::strtoul(buf, &end, 16);
  if (end == buf || x > 0xffff) return false;
  *v = static_cast<uint16_t>(x);
  return true;
}

// snprintf that says whether the whole text fit.
template <typename... A>
bool fmt(char* out, size_t cap, const char* f, A... a) {
  const int n = std::snprintf(out, cap, f, a...);
  return n >= 0 && static_cast<size_t>(n) < cap;
}

uint32_t nodeNumber(const char* name) { return static_cast<uint32_t>(std::strtoul(name + 5, nullptr, 10)); }

}  // namespace

uint32_t findNodes(const char* sysfs_root, uint16_t vid, uint16_t pid, const char* serial, VideoNode* out,
                   uint32_t cap) {
  char dir[PATH_MAX];
  if (!fmt(dir, sizeof dir, "%s/class/video4linux", sysfs_root)) return 0;
  DIR* d = opendir(dir);
  if (!d) return 0;
  uint32_t n = 0;
  while (dirent* e = readdir(d)) {
    if (std::strncmp(e->d_name, "video", 5) != 0 || std::strlen(e->d_name) >= sizeof out[0].name) continue;
    if (n >= cap) break;
    VideoNode v;
    if (!fmt(v.name, sizeof v.name, "%s", e->d_name)) continue;
    char p[PATH_MAX];
    if (!fmt(p, sizeof p, "%s/%s/device/../idVendor", dir, e->d_name)) continue;
    if (!readHex16(p, &v.vid) || v.vid != vid) continue;
    if (!fmt(p, sizeof p, "%s/%s/device/../idProduct", dir, e->d_name)) continue;
    if (!readHex16(p, &v.pid) || v.pid != pid) continue;
    if (!fmt(p, sizeof p, "%s/%s/device/../serial", dir, e->d_name)) continue;
    if (!readAttr(p, v.serial, sizeof v.serial)) v.serial[0] = '\0';
    if (serial && serial[0] && std::strcmp(serial, v.serial) != 0) continue;
    if (!fmt(p, sizeof p, "%s/%s/device/..", dir, e->d_name)) continue;
    char real[PATH_MAX];
    if (!realpath(p, real)) continue;
    if (!fmt(v.usb_path, sizeof v.usb_path, "%s", real)) continue;
    out[n++] = v;
  }
  closedir(d);
  std::sort(out, out + n, [](const VideoNode& a, const VideoNode& b) {
    const int c = std::strcmp(a.usb_path, b.usb_path);
    return c != 0 ? c < 0 : nodeNumber(a.name) < nodeNumber(b.name);
  });
  return n;
}

}  // namespace drv::uvc
