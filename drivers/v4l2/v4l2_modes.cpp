#include "drivers/v4l2/v4l2_modes.hpp"

#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace drv::v4l2 {
namespace {

uint32_t fpsOf(const v4l2_fract& f) { return f.numerator ? (f.denominator + f.numerator / 2) / f.numerator : 0; }

void listIntervals(V4l2Io& io, int fd, ListedMode& m) {
  v4l2_frmivalenum iv{};
  iv.pixel_format = m.fourcc;
  iv.width = m.width;
  iv.height = m.height;
  for (iv.index = 0; iv.index < 32; ++iv.index) {
    if (io.ioctl(fd, VIDIOC_ENUM_FRAMEINTERVALS, &iv) < 0) return;
    if (iv.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
      const uint32_t fps = fpsOf(iv.discrete);
      if (fps && m.fps_count < 8) m.fps[m.fps_count++] = fps;
    } else {
      // Interval range: the longest interval is the lowest rate.
      m.fps_min = fpsOf(iv.stepwise.max);
      m.fps_max = fpsOf(iv.stepwise.min);
      return;
    }
  }
}

void add(ModeList& out, const ListedMode& m) {
  if (out.count < kMaxListedModes) out.modes[out.count++] = m;
  else out.truncated = true;
}

}  // namespace

bool ModeList::hasFormat(uint32_t fourcc) const {
  for (uint32_t i = 0; i < count; ++i)
    if (modes[i].fourcc == fourcc) return true;
  return false;
}

int listModes(V4l2Io& io, int fd, ModeList& out) {
  out.count = 0;
  out.truncated = false;
  v4l2_fmtdesc fd_desc{};
  fd_desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (fd_desc.index = 0; fd_desc.index < 32; ++fd_desc.index) {
    const int r = io.ioctl(fd, VIDIOC_ENUM_FMT, &fd_desc);
    if (r == -EINVAL) break;  // the end of the list
    if (r < 0) return r;
    v4l2_frmsizeenum fs{};
    fs.pixel_format = fd_desc.pixelformat;
    bool any = false;
    for (fs.index = 0; fs.index < 32; ++fs.index) {
      if (io.ioctl(fd, VIDIOC_ENUM_FRAMESIZES, &fs) < 0) break;
      ListedMode m;
      m.fourcc = fd_desc.pixelformat;
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        m.width = fs.discrete.width;
        m.height = fs.discrete.height;
        listIntervals(io, fd, m);
        add(out, m);
        any = true;
      } else {
        // A size range: list its corners; nearestMode() works on the listed sizes.
        const uint32_t ws[2] = {fs.stepwise.min_width, fs.stepwise.max_width};
        const uint32_t hs[2] = {fs.stepwise.min_height, fs.stepwise.max_height};
        for (int k = 0; k < 2; ++k) {
          m.width = ws[k];
          m.height = hs[k];
          m.fps_count = 0;
          listIntervals(io, fd, m);
          add(out, m);
        }
        any = true;
        break;
      }
    }
    if (!any) {
      ListedMode m;
      m.fourcc = fd_desc.pixelformat;
      add(out, m);
    }
  }
  return 0;
}

bool nearestMode(const ModeList& list, uint32_t fourcc, uint32_t width, uint32_t height, uint32_t fps,
                 uint32_t max_pixels, uint32_t* out_width, uint32_t* out_height, uint32_t* out_fps) {
  const ListedMode* best = nullptr;
  uint64_t best_d = ~uint64_t{0};
  for (uint32_t i = 0; i < list.count; ++i) {
    const ListedMode& m = list.modes[i];
    if (m.fourcc != fourcc || m.width == 0 || m.height == 0) continue;
    if (max_pixels && uint64_t{m.width} * m.height > max_pixels) continue;
    const uint64_t d = uint64_t(m.width > width ? m.width - width : width - m.width) +
                       uint64_t(m.height > height ? m.height - height : height - m.height);
    if (d < best_d) best_d = d, best = &m;
  }
  if (!best) return false;
  *out_width = best->width;
  *out_height = best->height;
  uint32_t f = 0;
  if (best->fps_count) {
    uint32_t best_fd = ~0u;
    for (uint32_t k = 0; k < best->fps_count; ++k) {
      const uint32_t c = best->fps[k];
      const uint32_t dd = c > fps ? c - fps : fps - c;
      if (dd < best_fd || (dd == best_fd && c > f)) best_fd = dd, f = c;
    }
  } else if (best->fps_max) {
    f = std::clamp(fps, best->fps_min, best->fps_max);
  } else {
    f = fps;  // the node lists no rates: ask for the configured one
  }
  *out_fps = f;
  return true;
}

void fourccName(uint32_t c, char out[5]) {
  for (int i = 0; i < 4; ++i) {
    const char ch = static_cast<char>((c >> (8 * i)) & 0xff);
    out[i] = (ch >= 32 && ch < 127) ? ch : '?';
  }
  out[4] = '\0';
  for (int i = 3; i > 0 && out[i] == ' '; --i) out[i] = '\0';
}

void describeModes(const ModeList& list, char* out, size_t cap) {
  if (cap == 0) return;
  out[0] = '\0';
  size_t n = 0;
  auto put = [&](const char* s) {
    const size_t l = std::strlen(s);
    if (n + l + 4 >= cap) {
      if (n + 4 < cap) std::memcpy(out + n, "...", 4), n += 3;
      n = cap;  // full
      return;
    }
    std::memcpy(out + n, s, l + 1);
    n += l;
  };
  for (uint32_t i = 0; i < list.count && n < cap; ++i) {
    const ListedMode& m = list.modes[i];
    char name[5], item[96];
    fourccName(m.fourcc, name);
    int k = std::snprintf(item, sizeof item, "%s%s", i ? ", " : "", name);
    if (m.width) k += std::snprintf(item + k, sizeof item - k, " %ux%u", m.width, m.height);
    for (uint32_t f = 0; f < m.fps_count && k < 80; ++f)
      k += std::snprintf(item + k, sizeof item - k, "%s%u", f ? "/" : "@", m.fps[f]);
    if (!m.fps_count && m.fps_max) std::snprintf(item + k, sizeof item - k, "@%u-%u", m.fps_min, m.fps_max);
    put(item);
  }
  if (list.count == 0) put("no capture formats");
}

}  // namespace drv::v4l2
