#include "drivers/v4l2/v4l2_io.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>

namespace drv::v4l2 {

int SystemIo::open(const char* path, int flags) {
  const int fd = ::open(path, flags | O_CLOEXEC);
  return fd >= 0 ? fd : -errno;
}

void SystemIo::close(int fd) { ::close(fd); }

int SystemIo::ioctl(int fd, unsigned long request, void* arg) {
  for (int tries = 0; tries < 8; ++tries) {
    if (::ioctl(fd, request, arg) == 0) return 0;
    if (errno != EINTR) return -errno;
  }
  return -EINTR;
}

int SystemIo::pollReadable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0) return errno == EINTR ? 0 : -errno;
  if (r == 0) return 0;
  if (p.revents & POLLNVAL) return -EBADF;
  return 1;  // readable, or POLLERR/POLLHUP: the dequeue that follows says which errno
}

void* SystemIo::mmap(size_t length, int fd, off_t offset) {
  void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset);
  return p == MAP_FAILED ? nullptr : p;
}

void SystemIo::munmap(void* p, size_t length) { ::munmap(p, length); }

}  // namespace drv::v4l2
