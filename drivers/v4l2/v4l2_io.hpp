// The system calls the V4L2 driver makes, behind a seam. SystemIo is the real thing; tests replace the
// calls that an emulated device node cannot serve (umockdev emulates ioctl on a socket, where mmap and
// poll do not work) and inject faults.
#pragma once

#include <sys/types.h>

#include <cstddef>

namespace drv::v4l2 {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  //! A file descriptor, or -errno.
  virtual int open(const char* path, int flags) = 0;
  virtual void close(int fd) = 0;
  //! 0, or -errno (EINTR is retried inside).
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  //! 1: readable (a buffer can be dequeued), 0: timed out, -errno.
  virtual int pollReadable(int fd, int timeout_ms) = 0;
  //! A shared read/write mapping, or nullptr.
  virtual void* mmap(size_t length, int fd, off_t offset) = 0;
  virtual void munmap(void* p, size_t length) = 0;
};

//! open(2), close(2), ioctl(2), poll(2), mmap(2), munmap(2).
class SystemIo final : public V4l2Io {
 public:
  int open(const char* path, int flags) override;
  void close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  int pollReadable(int fd, int timeout_ms) override;
  void* mmap(size_t length, int fd, off_t offset) override;
  void munmap(void* p, size_t length) override;
};

}  // namespace drv::v4l2
