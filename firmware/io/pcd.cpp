#include "firmware/io/pcd.hpp"

#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <string_view>

#include "firmware/io/lzf.hpp"
#include "firmware/io/text_util.hpp"

namespace fw::io {

static_assert(std::endian::native == std::endian::little, "PCD binary data is read as little-endian");

const char* pcdEncodingName(PcdEncoding e) {
  switch (e) {
    case PcdEncoding::Ascii: return "ascii";
    case PcdEncoding::Binary: return "binary";
    case PcdEncoding::BinaryCompressed: return "binary_compressed";
  }
  return "?";
}

namespace {

using detail::quote;

struct Field {
  std::string_view name;
  uint32_t size = 4;        // bytes per value
  char type = 'F';          // F, I or U
  uint32_t count = 1;       // values per point
  uint64_t offset = 0;      // byte offset inside a binary record
  uint64_t soa_offset = 0;  // byte offset of this field's block in binary_compressed data
  bool padding() const { return name == "_"; }
  uint64_t bytes() const { return uint64_t{size} * count; }
};

struct Header {
  std::vector<Field> fields;
  uint32_t fields_line = 0, size_line = 0, type_line = 0, count_line = 0;
  bool have_width = false, have_height = false, have_points = false, have_viewpoint = false, have_version = false;
  uint64_t width = 0, height = 0, points = 0;
  PcdEncoding encoding = PcdEncoding::Ascii;
  std::size_t data_offset = 0;  // first byte after the DATA line
  uint32_t data_line = 0;       // line number of that byte (for ascii messages)
  int ix = -1, iy = -1, iz = -1;
  uint64_t values_per_point = 0;
  uint64_t point_bytes = 0;   // binary record size
  uint64_t packed_bytes = 0;  // per point in binary_compressed (padding fields excluded)
};

// Reads one stored value of field `f` at `p` (little-endian) as double.
double readValue(const Field& f, const uint8_t* p) {
  switch (f.type) {
    case 'F':
      if (f.size == 4) {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      } else {
        double v;
        std::memcpy(&v, p, 8);
        return v;
      }
    case 'I':
      switch (f.size) {
        case 1: {
          int8_t v;
          std::memcpy(&v, p, 1);
          return v;
        }
        case 2: {
          int16_t v;
          std::memcpy(&v, p, 2);
          return v;
        }
        case 4: {
          int32_t v;
          std::memcpy(&v, p, 4);
          return v;
        }
        default: {
          int64_t v;
          std::memcpy(&v, p, 8);
          return static_cast<double>(v);
        }
      }
    default:
      switch (f.size) {
        case 1: return p[0];
        case 2: {
          uint16_t v;
          std::memcpy(&v, p, 2);
          return v;
        }
        case 4: {
          uint32_t v;
          std::memcpy(&v, p, 4);
          return v;
        }
        default: {
          uint64_t v;
          std::memcpy(&v, p, 8);
          return static_cast<double>(v);
        }
      }
  }
}

// double -> float without the undefined behaviour of an out-of-range conversion.
float toFloat(double d) {
  if (std::isfinite(d) && std::fabs(d) > static_cast<double>(FLT_MAX)) return d > 0 ? INFINITY : -INFINITY;
  return static_cast<float>(d);
}

bool validTypeSize(char type, uint32_t size) {
  if (type == 'F') return size == 4 || size == 8;
  return (type == 'I' || type == 'U') && (size == 1 || size == 2 || size == 4 || size == 8);
}

// Parses a per-field list line (SIZE, TYPE, COUNT) after checking it matches FIELDS.
Status checkListLine(const char* name, uint32_t line, std::string_view key, const Header& h,
                     const std::vector<std::string_view>& tok, uint32_t* seen_line, fw::ErrorText* err) {
  if (h.fields_line == 0) {
    return fw::fail(err, Status::BadData, "%s:%u: %s before FIELDS", name, line, quote(key).s);
  }
  if (*seen_line != 0) {
    return fw::fail(err, Status::BadData, "%s:%u: second %s line (first at line %u)", name, line, quote(key).s,
                    *seen_line);
  }
  if (tok.size() - 1 != h.fields.size()) {
    return fw::fail(err, Status::BadData, "%s:%u: %s has %zu entries, FIELDS has %zu", name, line, quote(key).s,
                    tok.size() - 1, h.fields.size());
  }
  *seen_line = line;
  return Status::Ok;
}

Status parseHeader(const uint8_t* data, std::size_t size, const char* name, Header* h, fw::ErrorText* err) {
  std::vector<std::string_view> tok;
  std::size_t pos = 0;
  uint32_t line = 0;
  uint32_t width_line = 0, height_line = 0, points_line = 0;
  for (;;) {
    if (pos >= size) {
      return fw::fail(err, Status::BadData, "%s:%u: end of file before the DATA line (not a PCD file?)", name, line);
    }
    const std::string_view text = detail::nextLine(data, size, &pos);
    ++line;
    detail::tokenize(text, &tok);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string_view key = tok[0];

    if (key == "VERSION") {
      if (h->have_version) return fw::fail(err, Status::BadData, "%s:%u: second VERSION line", name, line);
      h->have_version = true;
      continue;
    }
    if (key == "FIELDS" || key == "COLUMNS") {
      if (h->fields_line != 0) {
        return fw::fail(err, Status::BadData, "%s:%u: second FIELDS line (first at line %u)", name, line,
                        h->fields_line);
      }
      if (tok.size() < 2) return fw::fail(err, Status::BadData, "%s:%u: FIELDS lists no fields", name, line);
      if (tok.size() - 1 > kMaxPcdFields) {
        return fw::fail(err, Status::BadData, "%s:%u: %zu FIELDS, more than the limit of %u", name, line,
                        tok.size() - 1, kMaxPcdFields);
      }
      h->fields_line = line;
      h->fields.resize(tok.size() - 1);
      for (std::size_t i = 1; i < tok.size(); ++i) h->fields[i - 1].name = tok[i];
      continue;
    }
    if (key == "SIZE") {
      FW_TRY(checkListLine(name, line, key, *h, tok, &h->size_line, err));
      for (std::size_t i = 1; i < tok.size(); ++i) {
        uint64_t v = 0;
        if (!detail::parseUint(tok[i], 8, &v) || (v != 1 && v != 2 && v != 4 && v != 8)) {
          return fw::fail(err, Status::BadData, "%s:%u: SIZE '%s' of field '%s' is not 1, 2, 4 or 8", name, line,
                          quote(tok[i]).s, quote(h->fields[i - 1].name).s);
        }
        h->fields[i - 1].size = static_cast<uint32_t>(v);
      }
      continue;
    }
    if (key == "TYPE") {
      FW_TRY(checkListLine(name, line, key, *h, tok, &h->type_line, err));
      for (std::size_t i = 1; i < tok.size(); ++i) {
        if (tok[i].size() != 1 || (tok[i][0] != 'F' && tok[i][0] != 'I' && tok[i][0] != 'U')) {
          return fw::fail(err, Status::BadData, "%s:%u: TYPE '%s' of field '%s' is not F, I or U", name, line,
                          quote(tok[i]).s, quote(h->fields[i - 1].name).s);
        }
        h->fields[i - 1].type = tok[i][0];
      }
      continue;
    }
    if (key == "COUNT") {
      FW_TRY(checkListLine(name, line, key, *h, tok, &h->count_line, err));
      for (std::size_t i = 1; i < tok.size(); ++i) {
        uint64_t v = 0;
        if (!detail::parseUint(tok[i], kMaxPcdValuesPerPoint, &v) || v == 0) {
          return fw::fail(err, Status::BadData, "%s:%u: COUNT '%s' of field '%s' is not a number in 1..%u", name, line,
                          quote(tok[i]).s, quote(h->fields[i - 1].name).s, kMaxPcdValuesPerPoint);
        }
        h->fields[i - 1].count = static_cast<uint32_t>(v);
      }
      continue;
    }
    if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      uint32_t* seen = key == "WIDTH" ? &width_line : key == "HEIGHT" ? &height_line : &points_line;
      uint64_t* value = key == "WIDTH" ? &h->width : key == "HEIGHT" ? &h->height : &h->points;
      if (*seen != 0) {
        return fw::fail(err, Status::BadData, "%s:%u: second %s line (first at line %u)", name, line, quote(key).s,
                        *seen);
      }
      if (tok.size() != 2) {
        return fw::fail(err, Status::BadData, "%s:%u: %s needs one number, got %zu", name, line, quote(key).s,
                        tok.size() - 1);
      }
      if (!detail::parseUint(tok[1], kMaxPcdPoints, value)) {
        return fw::fail(err, Status::BadData, "%s:%u: %s '%s' is not a whole number in 0..%llu", name, line,
                        quote(key).s, quote(tok[1]).s, static_cast<unsigned long long>(kMaxPcdPoints));
      }
      *seen = line;
      continue;
    }
    if (key == "VIEWPOINT") {
      if (h->have_viewpoint) return fw::fail(err, Status::BadData, "%s:%u: second VIEWPOINT line", name, line);
      if (tok.size() != 8) {
        return fw::fail(err, Status::BadData, "%s:%u: VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz), got %zu", name,
                        line, tok.size() - 1);
      }
      for (std::size_t i = 1; i < tok.size(); ++i) {
        double v = 0;
        if (!detail::parseReal(tok[i], &v)) {
          return fw::fail(err, Status::BadData, "%s:%u: VIEWPOINT value '%s' is not a number", name, line,
                          quote(tok[i]).s);
        }
      }
      h->have_viewpoint = true;
      continue;
    }
    if (key == "DATA") {
      if (tok.size() != 2) {
        return fw::fail(err, Status::BadData, "%s:%u: DATA needs one of ascii, binary, binary_compressed", name, line);
      }
      if (tok[1] == "ascii") {
        h->encoding = PcdEncoding::Ascii;
      } else if (tok[1] == "binary") {
        h->encoding = PcdEncoding::Binary;
      } else if (tok[1] == "binary_compressed") {
        h->encoding = PcdEncoding::BinaryCompressed;
      } else {
        return fw::fail(err, Status::BadData, "%s:%u: DATA '%s' is not ascii, binary or binary_compressed", name, line,
                        quote(tok[1]).s);
      }
      h->data_offset = pos;
      h->data_line = line + 1;
      break;
    }
    return fw::fail(err, Status::BadData,
                    "%s:%u: unknown header keyword '%s' (expected VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, "
                    "HEIGHT, VIEWPOINT, POINTS or DATA)",
                    name, line, quote(key).s);
  }
  const uint32_t data_line = h->data_line - 1;

  // Fields: types, x/y/z, layout.
  if (h->fields_line == 0) return fw::fail(err, Status::BadData, "%s:%u: no FIELDS line before DATA", name, data_line);
  uint64_t offset = 0, packed = 0, values = 0;
  for (std::size_t i = 0; i < h->fields.size(); ++i) {
    Field& f = h->fields[i];
    if (!validTypeSize(f.type, f.size)) {
      return fw::fail(err, Status::BadData, "%s:%u: field '%s' has TYPE %c with SIZE %u (F takes 4 or 8)", name,
                      h->type_line != 0 ? h->type_line : h->size_line, quote(f.name).s, f.type, f.size);
    }
    int* slot = f.name == "x" ? &h->ix : f.name == "y" ? &h->iy : f.name == "z" ? &h->iz : nullptr;
    if (slot != nullptr) {
      if (*slot >= 0) {
        return fw::fail(err, Status::BadData, "%s:%u: field '%s' appears twice", name, h->fields_line, quote(f.name).s);
      }
      if (f.count != 1) {
        return fw::fail(err, Status::BadData, "%s:%u: field '%s' has COUNT %u, expected 1", name, h->count_line,
                        quote(f.name).s, f.count);
      }
      *slot = static_cast<int>(i);
    }
    f.offset = offset;
    offset += f.bytes();
    if (!f.padding()) packed += f.bytes();
    values += f.count;
  }
  if (values > kMaxPcdValuesPerPoint) {
    return fw::fail(err, Status::BadData, "%s:%u: %llu values per point, more than the limit of %u", name,
                    h->count_line, static_cast<unsigned long long>(values), kMaxPcdValuesPerPoint);
  }
  if (h->ix < 0 || h->iy < 0 || h->iz < 0) {
    const char* missing = h->ix < 0 ? "x" : h->iy < 0 ? "y" : "z";
    return fw::fail(err, Status::BadData, "%s:%u: no field '%s' (x, y and z are required)", name, h->fields_line,
                    missing);
  }
  h->values_per_point = values;
  h->point_bytes = offset;
  h->packed_bytes = packed;

  // Dimensions, as PCL reconciles them (WIDTH/HEIGHT/POINTS are each <= kMaxPcdPoints, so products fit).
  if (width_line == 0 && height_line == 0) {
    if (points_line == 0) {
      return fw::fail(err, Status::BadData, "%s:%u: no WIDTH, HEIGHT or POINTS before DATA", name, data_line);
    }
    h->width = h->points;
    h->height = 1;
  } else if (height_line == 0) {
    h->height = 1;
  } else if (width_line == 0) {
    return fw::fail(err, Status::BadData, "%s:%u: HEIGHT given but no WIDTH", name, height_line);
  }
  if (points_line == 0) h->points = h->width * h->height;
  if (h->width * h->height != h->points) {
    return fw::fail(err, Status::BadData, "%s:%u: WIDTH %llu x HEIGHT %llu != POINTS %llu", name,
                    points_line != 0 ? points_line : data_line, static_cast<unsigned long long>(h->width),
                    static_cast<unsigned long long>(h->height), static_cast<unsigned long long>(h->points));
  }
  if (h->points > kMaxPcdPoints) {
    return fw::fail(err, Status::BadData, "%s:%u: WIDTH x HEIGHT = %llu points, more than the limit of %llu", name,
                    data_line, static_cast<unsigned long long>(h->points),
                    static_cast<unsigned long long>(kMaxPcdPoints));
  }
  return Status::Ok;
}

// Appends one point, honouring skip_non_finite.
inline void addPoint(PointCloud* cloud, const PcdReadOptions& options, hal::Vec3 p) {
  const bool finite = std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
  if (!finite) {
    ++cloud->non_finite;
    if (options.skip_non_finite) return;
  }
  cloud->points.push_back(p);
}

Status readAscii(const uint8_t* data, std::size_t size, const char* name, const Header& h,
                 const PcdReadOptions& options, PointCloud* cloud, fw::ErrorText* err) {
  const std::size_t avail = size - h.data_offset;
  // Each value needs at least one character and one separator: refuse absurd POINTS before allocating.
  const uint64_t min_bytes = h.points * h.values_per_point * 2;
  if (h.points > 0 && min_bytes - 1 > avail) {
    return fw::fail(err, Status::BadData,
                    "%s:%u: ascii data truncated: %llu points of %llu values need at least %llu bytes, %zu left", name,
                    h.data_line, static_cast<unsigned long long>(h.points),
                    static_cast<unsigned long long>(h.values_per_point), static_cast<unsigned long long>(min_bytes - 1),
                    avail);
  }
  cloud->points.reserve(static_cast<std::size_t>(h.points));
  // For each token position: which coordinate it feeds (0, 1, 2) or -1, and whether it is an F4 value.
  std::vector<int8_t> coord(static_cast<std::size_t>(h.values_per_point), -1);
  std::vector<uint8_t> as_float(coord.size(), 0);
  {
    std::size_t t = 0;
    for (std::size_t i = 0; i < h.fields.size(); ++i) {
      const Field& f = h.fields[i];
      for (uint32_t c = 0; c < f.count; ++c, ++t) {
        const int fi = static_cast<int>(i);
        coord[t] = fi == h.ix ? 0 : fi == h.iy ? 1 : fi == h.iz ? 2 : -1;
        as_float[t] = f.type == 'F' && f.size == 4;
      }
    }
  }
  std::vector<std::string_view> tok;
  tok.reserve(coord.size());
  std::size_t pos = h.data_offset;
  uint32_t line = h.data_line - 1;
  uint64_t read = 0;
  while (pos < size) {
    const std::string_view text = detail::nextLine(data, size, &pos);
    ++line;
    detail::tokenize(text, &tok);
    if (tok.empty()) continue;
    if (read == h.points) {
      return fw::fail(err, Status::BadData, "%s:%u: data beyond the %llu points the header declares", name, line,
                      static_cast<unsigned long long>(h.points));
    }
    if (tok.size() != coord.size()) {
      return fw::fail(err, Status::BadData, "%s:%u: %zu values, expected %zu (one per FIELDS value)", name, line,
                      tok.size(), coord.size());
    }
    float xyz[3] = {0, 0, 0};
    for (std::size_t t = 0; t < tok.size(); ++t) {
      bool ok;
      float fv = 0;
      if (as_float[t]) {
        ok = detail::parseReal(tok[t], &fv);
      } else {
        double dv = 0;
        ok = detail::parseReal(tok[t], &dv);
        fv = toFloat(dv);
      }
      if (!ok) {
        return fw::fail(err, Status::BadData, "%s:%u: value %zu '%s' is not a number (or out of range)", name, line,
                        t + 1, quote(tok[t]).s);
      }
      if (coord[t] >= 0) xyz[coord[t]] = fv;
    }
    addPoint(cloud, options, {xyz[0], xyz[1], xyz[2]});
    ++read;
  }
  if (read != h.points) {
    return fw::fail(err, Status::BadData, "%s:%u: end of file after %llu of %llu points", name, line,
                    static_cast<unsigned long long>(read), static_cast<unsigned long long>(h.points));
  }
  return Status::Ok;
}

Status readBinary(const uint8_t* data, std::size_t size, const char* name, const Header& h,
                  const PcdReadOptions& options, PointCloud* cloud, fw::ErrorText* err) {
  const std::size_t avail = size - h.data_offset;
  const uint64_t need = h.points * h.point_bytes;
  if (need > avail) {
    return fw::fail(err, Status::BadData,
                    "%s: offset %zu: binary data truncated: %llu points x %llu bytes = %llu bytes, %zu in the file",
                    name, h.data_offset, static_cast<unsigned long long>(h.points),
                    static_cast<unsigned long long>(h.point_bytes), static_cast<unsigned long long>(need), avail);
  }
  cloud->points.reserve(static_cast<std::size_t>(h.points));
  const Field& fx = h.fields[h.ix];
  const Field& fy = h.fields[h.iy];
  const Field& fz = h.fields[h.iz];
  const uint8_t* base = data + h.data_offset;
  for (uint64_t i = 0; i < h.points; ++i) {
    const uint8_t* rec = base + i * h.point_bytes;
    addPoint(cloud, options,
             {toFloat(readValue(fx, rec + fx.offset)), toFloat(readValue(fy, rec + fy.offset)),
              toFloat(readValue(fz, rec + fz.offset))});
  }
  return Status::Ok;
}

Status readCompressed(const uint8_t* data, std::size_t size, const char* name, Header* h, const PcdReadOptions& options,
                      PointCloud* cloud, fw::ErrorText* err) {
  const std::size_t avail = size - h->data_offset;
  if (avail < 8) {
    return fw::fail(err, Status::BadData, "%s: offset %zu: binary_compressed data truncated: %zu of the 8 size bytes",
                    name, h->data_offset, avail);
  }
  uint32_t csize = 0, usize = 0;
  std::memcpy(&csize, data + h->data_offset, 4);
  std::memcpy(&usize, data + h->data_offset + 4, 4);
  if (csize > avail - 8) {
    return fw::fail(err, Status::BadData, "%s: offset %zu: compressed size %u, only %zu bytes follow", name,
                    h->data_offset, csize, avail - 8);
  }
  const uint64_t need = h->points * h->packed_bytes;
  if (usize < need) {
    return fw::fail(err, Status::BadData,
                    "%s: offset %zu: uncompressed size %u, expected %llu (%llu points x %llu bytes)", name,
                    h->data_offset + 4, usize, static_cast<unsigned long long>(need),
                    static_cast<unsigned long long>(h->points), static_cast<unsigned long long>(h->packed_bytes));
  }
  // A 3-byte LZF back-reference yields at most 264 bytes: anything more cannot be genuine.
  const uint64_t max_out = (uint64_t{csize} / 3 + 1) * 264;
  if (usize > max_out) {
    return fw::fail(err, Status::BadData, "%s: offset %zu: uncompressed size %u is impossible from %u LZF bytes", name,
                    h->data_offset + 4, usize, csize);
  }
  std::vector<uint8_t> buf(usize);
  fw::ErrorText lzf_err;
  const Result<std::size_t> got = lzfDecompress(data + h->data_offset + 8, csize, buf.data(), buf.size(), &lzf_err);
  if (!got.ok()) {
    return fw::fail(err, Status::BadData, "%s: binary_compressed data at offset %zu: %s", name, h->data_offset + 8,
                    lzf_err.text);
  }
  if (got.value() != usize) {
    return fw::fail(err, Status::BadData, "%s: offset %zu: LZF data gives %zu bytes, the header says %u", name,
                    h->data_offset + 8, got.value(), usize);
  }
  uint64_t soa = 0;
  for (Field& f : h->fields) {
    if (f.padding()) continue;
    f.soa_offset = soa;
    soa += h->points * f.bytes();
  }
  cloud->points.reserve(static_cast<std::size_t>(h->points));
  const Field& fx = h->fields[h->ix];
  const Field& fy = h->fields[h->iy];
  const Field& fz = h->fields[h->iz];
  const uint8_t* b = buf.data();
  for (uint64_t i = 0; i < h->points; ++i) {
    addPoint(cloud, options,
             {toFloat(readValue(fx, b + fx.soa_offset + i * fx.size)),
              toFloat(readValue(fy, b + fy.soa_offset + i * fy.size)),
              toFloat(readValue(fz, b + fz.soa_offset + i * fz.size))});
  }
  return Status::Ok;
}

void appendf(std::vector<uint8_t>* out, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void appendf(std::vector<uint8_t>* out, const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  va_list again;
  va_copy(again, args);
  char buf[64];
  const int n = std::vsnprintf(buf, sizeof buf, fmt, args);
  va_end(args);
  if (n > 0 && static_cast<std::size_t>(n) < sizeof buf) {
    out->insert(out->end(), buf, buf + n);
  } else if (n > 0) {
    const std::size_t at = out->size();
    out->resize(at + static_cast<std::size_t>(n) + 1);
    std::vsnprintf(reinterpret_cast<char*>(out->data() + at), static_cast<std::size_t>(n) + 1, fmt, again);
    out->pop_back();  // the terminating NUL
  }
  va_end(again);
}

void appendBytes(std::vector<uint8_t>* out, const void* p, std::size_t n) {
  const uint8_t* b = static_cast<const uint8_t*>(p);
  out->insert(out->end(), b, b + n);
}

void appendAsciiFloat(std::vector<uint8_t>* out, float v) {
  if (std::isnan(v)) {
    appendBytes(out, "nan", 3);
  } else {
    appendf(out, "%.9g", static_cast<double>(v));
  }
}

}  // namespace

Status decodePcd(const uint8_t* data, std::size_t size, const char* name, const PcdReadOptions& options,
                 PointCloud* cloud, fw::ErrorText* err) {
  *cloud = PointCloud{};
  Header h;
  FW_TRY(parseHeader(data, size, name, &h, err));
  Status s = Status::Ok;
  switch (h.encoding) {
    case PcdEncoding::Ascii: s = readAscii(data, size, name, h, options, cloud, err); break;
    case PcdEncoding::Binary: s = readBinary(data, size, name, h, options, cloud, err); break;
    case PcdEncoding::BinaryCompressed: s = readCompressed(data, size, name, &h, options, cloud, err); break;
  }
  if (s != Status::Ok) {
    *cloud = PointCloud{};
    return s;
  }
  if (options.skip_non_finite && cloud->non_finite > 0) {
    cloud->width = static_cast<uint32_t>(cloud->points.size());
    cloud->height = 1;
  } else {
    cloud->width = static_cast<uint32_t>(h.width);
    cloud->height = static_cast<uint32_t>(h.height);
  }
  return Status::Ok;
}

Status readPcd(const char* path, PointCloud* cloud, fw::ErrorText* err, const PcdReadOptions& options) {
  *cloud = PointCloud{};
  std::vector<uint8_t> bytes;
  FW_TRY(readFileBytes(path, &bytes, err));
  return decodePcd(bytes.data(), bytes.size(), path, options, cloud, err);
}

Status encodePcd(const PointCloud& cloud, PcdEncoding encoding, std::vector<uint8_t>* out, fw::ErrorText* err) {
  out->clear();
  const std::size_t n = cloud.points.size();
  uint64_t width = cloud.width, height = cloud.height;
  // A cloud with no shape is written unorganised (n x 1); an empty 0 x 0 cloud keeps its shape.
  if (width == 0 && height == 0 && n > 0) {
    width = n;
    height = 1;
  }
  if (n > kMaxPcdPoints) {
    return fw::fail(err, Status::InvalidArg, "PCD: %zu points, more than the limit of %llu", n,
                    static_cast<unsigned long long>(kMaxPcdPoints));
  }
  if (width * height != n) {
    return fw::fail(err, Status::InvalidArg, "PCD: width %llu x height %llu != %zu points",
                    static_cast<unsigned long long>(width), static_cast<unsigned long long>(height), n);
  }
  appendf(out,
          "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
          "COUNT 1 1 1\nWIDTH %llu\nHEIGHT %llu\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS %zu\nDATA %s\n",
          static_cast<unsigned long long>(width), static_cast<unsigned long long>(height), n,
          pcdEncodingName(encoding));
  switch (encoding) {
    case PcdEncoding::Ascii:
      out->reserve(out->size() + n * 40);
      for (const hal::Vec3& p : cloud.points) {
        appendAsciiFloat(out, p.x);
        out->push_back(' ');
        appendAsciiFloat(out, p.y);
        out->push_back(' ');
        appendAsciiFloat(out, p.z);
        out->push_back('\n');
      }
      break;
    case PcdEncoding::Binary:
      out->reserve(out->size() + n * 12);
      for (const hal::Vec3& p : cloud.points) {
        const float v[3] = {p.x, p.y, p.z};
        appendBytes(out, v, sizeof v);
      }
      break;
    case PcdEncoding::BinaryCompressed: {
      // Field-major: all x, then all y, then all z (PCL's layout).
      std::vector<float> soa(3 * n);
      for (std::size_t i = 0; i < n; ++i) {
        soa[i] = cloud.points[i].x;
        soa[n + i] = cloud.points[i].y;
        soa[2 * n + i] = cloud.points[i].z;
      }
      const std::size_t raw = soa.size() * sizeof(float);
      std::vector<uint8_t> packed(lzfMaxCompressedSize(raw));
      const Result<std::size_t> c =
          lzfCompress(reinterpret_cast<const uint8_t*>(soa.data()), raw, packed.data(), packed.size());
      if (!c.ok()) return fw::fail(err, c.status(), "PCD: LZF compression of %zu bytes failed", raw);
      const uint32_t sizes[2] = {static_cast<uint32_t>(c.value()), static_cast<uint32_t>(raw)};
      appendBytes(out, sizes, sizeof sizes);
      appendBytes(out, packed.data(), c.value());
      break;
    }
  }
  return Status::Ok;
}

Status writePcd(const char* path, const PointCloud& cloud, PcdEncoding encoding, fw::ErrorText* err) {
  std::vector<uint8_t> bytes;
  const Status s = encodePcd(cloud, encoding, &bytes, err);
  return writeEncoded(path, s, bytes, err);
}

}  // namespace fw::io
