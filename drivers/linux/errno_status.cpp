#include "drivers/linux/errno_status.hpp"

#include <cerrno>

namespace drv::lnx {

fw::Status statusFromErrno(int err) {
  switch (err) {
    case 0: return fw::Status::Ok;
    case EAGAIN: return fw::Status::NotReady;  // EWOULDBLOCK is the same value on Linux
    case ETIMEDOUT: return fw::Status::Timeout;
    case ENOENT:
    case ENODEV:
    case ENXIO:
    case ENOTCONN:
    case ECONNREFUSED:
    case ESHUTDOWN:
    case EPIPE: return fw::Status::Disconnected;
    case EBUSY: return fw::Status::Busy;
    case EINVAL:
    case ERANGE:
    case EBADF: return fw::Status::InvalidArg;
    case ENOSPC:
    case ENOMEM:
    case ENOBUFS: return fw::Status::NoSpace;
    case ENOTTY:
    case EOPNOTSUPP:
    case ENOSYS: return fw::Status::Unsupported;
    default: return fw::Status::IoError;  // EIO, EACCES, EPERM, ...
  }
}

}  // namespace drv::lnx
