#include "firmware/record/writer.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "firmware/record/codec.hpp"

namespace fw::rec {

Status RecordingWriter::create(const char* path, uint32_t file_flags, fw::ErrorText* err) {
  (void)close();
  std::snprintf(path_, sizeof path_, "%s", path);
  fd_ = ::open(path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) return fw::fail(err, Status::IoError, "%s: cannot create: %s", path, std::strerror(errno));
  bytes_ = 0;
  index_ = 0;
  uint8_t h[kFileHeaderBytes] = {};
  std::memcpy(h, kFileMagic, sizeof kFileMagic);
  put16(h + 8, kVersionMajor);
  put16(h + 10, kVersionMinor);
  put32(h + 12, kFileHeaderBytes);
  put32(h + 16, file_flags);
  put32(h + 28, crc32Of(h, 28));
  return writeAll(h, sizeof h, err);
}

Status RecordingWriter::writeStart(const hal::TofDeviceInfo& info, const rt::PipelineParams& params,
                                   fw::ErrorText* err) {
  uint8_t inf[kInfoBytes];
  encodeInfo(info, inf);
  FW_TRY(chunk(kChunkInfo, inf, kInfoBytes, err));
  uint8_t conf[kConfigMaxBytes];
  const uint32_t n = encodeConfig(params, conf, sizeof conf);
  if (n == 0) return fw::fail(err, Status::NoSpace, "%s: configuration does not fit %u bytes", path_, kConfigMaxBytes);
  FW_TRY(chunk(kChunkConfig, conf, n, err));
  uint8_t bld[kBuildBytes];
  encodeBuild(ownBuildStamp(conf, n), bld);
  return chunk(kChunkBuild, bld, kBuildBytes, err);
}

Status RecordingWriter::chunk(uint32_t type, const uint8_t* payload, uint32_t n, fw::ErrorText* err) {
  if (fd_ < 0) return fw::fail(err, Status::NotReady, "recording is not open");
  uint8_t h[kChunkHeaderBytes];
  put32(h, kChunkSync);
  put32(h + 4, type);
  put32(h + 8, index_);
  put32(h + 12, n);
  put32(h + 16, crc32Of(payload, n));
  put32(h + 20, crc32Of(h, 20));
  FW_TRY(writeAll(h, sizeof h, err));
  FW_TRY(writeAll(payload, n, err));
  ++index_;
  return Status::Ok;
}

Status RecordingWriter::writeAll(const uint8_t* p, uint32_t n, fw::ErrorText* err) {
  while (n > 0) {
    const ssize_t w = ::write(fd_, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return fw::fail(err, Status::IoError, "%s: write failed at byte %llu: %s", path_,
                      static_cast<unsigned long long>(bytes_), std::strerror(errno));
    }
    p += w;
    n -= uint32_t(w);
    bytes_ += uint64_t(w);
  }
  return Status::Ok;
}

Status RecordingWriter::close(fw::ErrorText* err) {
  if (fd_ < 0) return Status::Ok;
  const int r = ::close(fd_);
  fd_ = -1;
  if (r != 0) return fw::fail(err, Status::IoError, "%s: close failed: %s", path_, std::strerror(errno));
  return Status::Ok;
}

}  // namespace fw::rec
