#include "firmware/io/file_bytes.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace fw::io {

Status readFileBytes(const char* path, std::vector<uint8_t>* bytes, fw::ErrorText* err) {
  bytes->clear();
  std::FILE* f = std::fopen(path, "rb");
  if (f == nullptr) return fw::fail(err, Status::IoError, "%s: cannot open: %s", path, std::strerror(errno));
  struct stat st {};
  if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
    std::fclose(f);
    return fw::fail(err, Status::IoError, "%s: not a regular file", path);
  }
  const uint64_t size = static_cast<uint64_t>(st.st_size);
  if (size > kMaxFileBytes) {
    std::fclose(f);
    return fw::fail(err, Status::Unsupported, "%s: %llu bytes is more than the %llu-byte limit", path,
                    static_cast<unsigned long long>(size), static_cast<unsigned long long>(kMaxFileBytes));
  }
  bytes->resize(static_cast<std::size_t>(size));
  const std::size_t got = size == 0 ? 0 : std::fread(bytes->data(), 1, bytes->size(), f);
  const bool read_error = std::ferror(f) != 0;
  std::fclose(f);
  if (read_error || got != bytes->size()) {
    bytes->clear();
    return fw::fail(err, Status::IoError, "%s: read %zu of %llu bytes", path, got,
                    static_cast<unsigned long long>(size));
  }
  return Status::Ok;
}

Status writeFileBytes(const char* path, const uint8_t* data, std::size_t size, fw::ErrorText* err) {
  std::FILE* f = std::fopen(path, "wb");
  if (f == nullptr) return fw::fail(err, Status::IoError, "%s: cannot create: %s", path, std::strerror(errno));
  const std::size_t put = size == 0 ? 0 : std::fwrite(data, 1, size, f);
  const int write_errno = errno;
  if (put != size) {
    std::fclose(f);
    return fw::fail(err, Status::IoError, "%s: wrote %zu of %zu bytes: %s", path, put, size,
                    std::strerror(write_errno));
  }
  if (std::fclose(f) != 0) return fw::fail(err, Status::IoError, "%s: close failed: %s", path, std::strerror(errno));
  return Status::Ok;
}

Status writeEncoded(const char* path, Status encoded, const std::vector<uint8_t>& bytes, fw::ErrorText* err) {
  if (encoded != Status::Ok) {
    if (err != nullptr) {
      err->prefix("%s: ", path);
      err->status = encoded;
    }
    return encoded;
  }
  return writeFileBytes(path, bytes.data(), bytes.size(), err);
}

}  // namespace fw::io
