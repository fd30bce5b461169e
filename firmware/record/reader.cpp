#include "firmware/record/reader.hpp"

#include <cerrno>
#include <cstdarg>
#include <cstring>
#include <new>

namespace fw::rec {

const char* chunkName(uint32_t type, char out[5]) {
  for (int i = 0; i < 4; ++i) {
    const char c = char(type >> (8 * i));
    out[i] = (c >= 0x20 && c < 0x7f) ? c : '?';
  }
  out[4] = 0;
  return out;
}

RecordingReader::RecordingReader()
    : payload_(std::make_unique<uint8_t[]>(payloadBytesFor(0))),
      payload_cap_(payloadBytesFor(0)),
      frame_(std::make_unique<hal::TofFrame>()) {}

RecordingReader::~RecordingReader() {
  if (f_) std::fclose(f_);
}

Status RecordingReader::fail(fw::ErrorText* err, const char* fmt, ...) {
  failed_ = true;
  if (err) {
    (void)err->set(Status::BadData, "%s: ", path_);
    va_list a;
    va_start(a, fmt);
    err->vappend(fmt, a);
    va_end(a);
  }
  return Status::BadData;
}

uint32_t RecordingReader::readUpTo(uint8_t* p, uint32_t n) {
  const size_t got = n ? std::fread(p, 1, n, f_) : 0;
  offset_ += got;
  return uint32_t(got);
}

Status RecordingReader::open(const char* path, fw::ErrorText* err) {
  if (f_) std::fclose(f_);
  offset_ = 0;
  index_ = 0;
  ended_ = failed_ = false;
  skipped_ = missing_ = 0;
  has_build_ = false;
  build_ = {};
  config_hash_ = 0;
  std::snprintf(path_, sizeof path_, "%s", path);
  f_ = std::fopen(path, "rb");
  if (!f_) return fw::fail(err, Status::IoError, "%s: cannot open: %s", path, std::strerror(errno));
  uint8_t h[kFileHeaderBytes];
  const uint32_t got = readUpTo(h, sizeof h);
  if (got < 8 || std::memcmp(h, kFileMagic, sizeof kFileMagic) != 0)
    return fail(err, "not a backreach recording (no BRREC file header)");
  if (got < sizeof h) return fail(err, "truncated file header (%u of %u bytes)", got, kFileHeaderBytes);
  if (get32(h + 28) != crc32Of(h, 28)) return fail(err, "file header CRC mismatch");
  const uint16_t major = get16(h + 8);
  minor_ = get16(h + 10);
  if (major != kVersionMajor) {
    failed_ = true;
    return fw::fail(err, Status::Unsupported, "%s: format version %u.%u, this build reads %u.x", path, major, minor_,
                    kVersionMajor);
  }
  if (get32(h + 12) != kFileHeaderBytes)
    return fail(err, "file header size %u, expected %u", get32(h + 12), kFileHeaderBytes);
  flags_ = get32(h + 16);
  uint32_t type = 0, n = 0;
  FW_TRY(readChunk(type, n, err));
  if (type != kChunkInfo) return fail(err, "first chunk is not INFO");
  fw::ErrorText e2;
  if (decodeInfo(payload_.get(), n, info_, &e2) != Status::Ok) return fail(err, "%s", e2.text);
  // Sized from the recording's own mode (INFO): a frame chunk larger than that mode needs is refused.
  const uint32_t pixels = uint32_t{info_.width} * info_.height;
  if (frame_->capacity() != pixels) {
    if (frame_->reserve(info_.width, info_.height) != Status::Ok || decoder_.reserve(pixels) != Status::Ok) {
      failed_ = true;
      return fw::fail(err, Status::NoSpace, "%s: no memory for frames of %ux%u", path, info_.width, info_.height);
    }
  }
  frame_->width = info_.width;
  frame_->height = info_.height;
  frame_->clearPlanes();
  if (payload_cap_ < payloadBytesFor(pixels)) {
    payload_cap_ = payloadBytesFor(pixels);
    payload_.reset(new (std::nothrow) uint8_t[payload_cap_]);
    if (!payload_) {
      payload_cap_ = 0;
      failed_ = true;
      return fw::fail(err, Status::NoSpace, "%s: no memory for %u-byte chunks", path, payloadBytesFor(pixels));
    }
  }
  FW_TRY(readChunk(type, n, err));
  if (type != kChunkConfig) return fail(err, "second chunk is not CONF");
  if (decodeConfig(payload_.get(), n, params_, &missing_, &e2) != Status::Ok) return fail(err, "%s", e2.text);
  config_hash_ = configHash(payload_.get(), n);
  if (minor_ >= kMinorWithBuild) {  // from 1.1 on, the writing build's identity follows
    FW_TRY(readChunk(type, n, err));
    if (type != kChunkBuild) return fail(err, "third chunk is not BILD (format %u.%u)", kVersionMajor, minor_);
    if (decodeBuild(payload_.get(), n, build_, &e2) != Status::Ok) return fail(err, "%s", e2.text);
    has_build_ = true;
  }
  return Status::Ok;
}

Status RecordingReader::readChunk(uint32_t& type, uint32_t& n, fw::ErrorText* err) {
  const uint64_t at = offset_;
  uint8_t h[kChunkHeaderBytes];
  const uint32_t got = readUpTo(h, sizeof h);
  if (got == 0) {
    if (std::ferror(f_)) return fail(err, "read error at byte %llu: %s", (unsigned long long)at, std::strerror(errno));
    return fail(err, "truncated: ends at byte %llu after chunk %u with no end chunk (not closed cleanly)",
                (unsigned long long)at, index_ ? index_ - 1 : 0);
  }
  if (got < sizeof h)
    return fail(err, "truncated chunk header at byte %llu (%u of %u bytes)", (unsigned long long)at, got,
                kChunkHeaderBytes);
  if (get32(h) != kChunkSync)
    return fail(err, "byte %llu: no chunk sync word (found 0x%08x)", (unsigned long long)at, get32(h));
  if (get32(h + 20) != crc32Of(h, 20))
    return fail(err, "chunk %u at byte %llu: header CRC mismatch", index_, (unsigned long long)at);
  type = get32(h + 4);
  n = get32(h + 12);
  char nm[5];
  if (get32(h + 8) != index_)
    return fail(err, "chunk at byte %llu: index %u, expected %u (a chunk is missing or repeated)",
                (unsigned long long)at, get32(h + 8), index_);
  if (n > payload_cap_)
    return fail(err, "chunk %u (%s) at byte %llu: payload of %u bytes exceeds the %u-byte limit", index_,
                chunkName(type, nm), (unsigned long long)at, n, payload_cap_);
  const uint32_t pg = readUpTo(payload_.get(), n);
  if (pg < n)
    return fail(err, "chunk %u (%s) at byte %llu: truncated payload (%u of %u bytes)", index_, chunkName(type, nm),
                (unsigned long long)at, pg, n);
  if (get32(h + 16) != crc32Of(payload_.get(), n))
    return fail(err, "chunk %u (%s) at byte %llu: payload CRC mismatch", index_, chunkName(type, nm),
                (unsigned long long)at);
  ++index_;
  return Status::Ok;
}

Status RecordingReader::next(ReadItem& item, fw::ErrorText* err) {
  if (!f_) return fw::fail(err, Status::NotReady, "no recording open");
  if (failed_) return Status::BadData;
  if (ended_) return Status::NotReady;
  for (;;) {
    item = {};
    item.offset = offset_;
    item.index = index_;
    uint32_t type = 0, n = 0;
    FW_TRY(readChunk(type, n, err));
    item.type = type;
    fw::ErrorText e2;
    char nm[5];
    Status s = Status::Ok;
    switch (type) {
      case kChunkFrame: s = decoder_.decode(payload_.get(), n, *frame_, meta_, &e2); break;
      case kChunkEyes: s = decodeEyes(payload_.get(), n, item.eyes, &e2); break;
      case kChunkMark: s = decodeMark(payload_.get(), n, item.mark, &e2); break;
      case kChunkEnd:
        s = decodeEnd(payload_.get(), n, item.end, &e2);
        if (s == Status::Ok) {
          ended_ = true;
          uint8_t extra;
          if (std::fread(&extra, 1, 1, f_) == 1)
            return fail(err, "bytes follow the end chunk at byte %llu", (unsigned long long)offset_);
        }
        break;
      case kChunkInfo:
      case kChunkConfig:
      case kChunkBuild:
        return fail(err, "chunk %u (%s) at byte %llu: repeated start chunk", item.index, chunkName(type, nm),
                    (unsigned long long)item.offset);
      default: ++skipped_; continue;  // a chunk type from a newer minor version: checked, then skipped
    }
    if (s != Status::Ok)
      return fail(err, "chunk %u at byte %llu: %s", item.index, (unsigned long long)item.offset, e2.text);
    return Status::Ok;
  }
}

}  // namespace fw::rec
