// PLY point-cloud reader: the `vertex` element of ascii / binary_little_endian /
// binary_big_endian 1.0 files. Rules in docs/import.md.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "import/import_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

enum class PlyType : std::uint8_t {
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kFloat32,
  kFloat64
};
enum class PlyFormat : std::uint8_t { kAscii, kBinaryLE, kBinaryBE };

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 1;
}

bool is_float(PlyType t) {
  return t == PlyType::kFloat32 || t == PlyType::kFloat64;
}

std::optional<PlyType> parse_type(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::kInt8;
  if (s == "uchar" || s == "uint8") return PlyType::kUint8;
  if (s == "short" || s == "int16") return PlyType::kInt16;
  if (s == "ushort" || s == "uint16") return PlyType::kUint16;
  if (s == "int" || s == "int32") return PlyType::kInt32;
  if (s == "uint" || s == "uint32") return PlyType::kUint32;
  if (s == "float" || s == "float32") return PlyType::kFloat32;
  if (s == "double" || s == "float64") return PlyType::kFloat64;
  return std::nullopt;
}

struct Property {
  std::string name;
  bool list = false;
  PlyType type = PlyType::kFloat32;
  PlyType count_type = PlyType::kUint8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  std::int64_t offset = 0;  // header line
};

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

// Reads values of the data section, ascii or binary, with bounds checks.
class Cursor {
 public:
  Cursor(std::span<const std::uint8_t> bytes, std::size_t pos, PlyFormat format,
         std::string_view name)
      : bytes_(bytes), pos_(pos), format_(format), name_(name) {}

  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return bytes_.size() - pos_; }
  // Ascii: moves past whitespace, so pos() is where the next value starts.
  void skip_space() {
    if (format_ != PlyFormat::kAscii) return;
    while (pos_ < bytes_.size() && is_space(bytes_[pos_])) ++pos_;
  }
  void set_context(const Element* e, std::uint64_t item) {
    element_ = e;
    item_ = item;
  }

  // One scalar value as a double (exact for every integer type).
  Result<double> scalar(PlyType t) {
    if (format_ == PlyFormat::kAscii) return ascii_value(t);
    const std::size_t n = type_size(t);
    if (remaining() < n) return truncated();
    std::uint8_t b[8];
    std::memcpy(b, bytes_.data() + pos_, n);
    if (format_ == PlyFormat::kBinaryBE) std::reverse(b, b + n);
    pos_ += n;
    switch (t) {
      case PlyType::kInt8:
        return static_cast<double>(static_cast<std::int8_t>(b[0]));
      case PlyType::kUint8:
        return static_cast<double>(b[0]);
      case PlyType::kInt16: {
        std::int16_t v;
        std::memcpy(&v, b, 2);
        return static_cast<double>(v);
      }
      case PlyType::kUint16: {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        return static_cast<double>(v);
      }
      case PlyType::kInt32: {
        std::int32_t v;
        std::memcpy(&v, b, 4);
        return static_cast<double>(v);
      }
      case PlyType::kUint32: {
        std::uint32_t v;
        std::memcpy(&v, b, 4);
        return static_cast<double>(v);
      }
      case PlyType::kFloat32: {
        float v;
        std::memcpy(&v, b, 4);
        return static_cast<double>(v);
      }
      case PlyType::kFloat64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0.0;
  }

  // Skips `n` scalars of type `t`.
  Result<void> skip(PlyType t, std::uint64_t n) {
    if (format_ == PlyFormat::kAscii) {
      for (std::uint64_t i = 0; i < n; ++i) {
        auto v = ascii_value(t);
        VOXDAG_RETURN_IF_ERROR(v);
      }
      return {};
    }
    const std::size_t size = type_size(t);
    if (n > remaining() / size) return truncated();
    pos_ += static_cast<std::size_t>(n) * size;
    return {};
  }

  // Skips a whole property value (scalar or list).
  Result<void> skip_property(const Property& p) {
    if (!p.list) return skip(p.type, 1);
    const std::size_t at = pos_;
    auto n = scalar(p.count_type);
    VOXDAG_RETURN_IF_ERROR(n);
    if (*n < 0) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{}list '{}' has negative length {}", where(), p.name, *n),
                  std::string(name_), static_cast<std::int64_t>(at));
    }
    return skip(p.type, static_cast<std::uint64_t>(*n));
  }

  tl::unexpected<Error> truncated() const {
    return fail(ErrorCode::kTruncated, fmt::format("{}file ends inside the data", where()),
                std::string(name_), static_cast<std::int64_t>(pos_));
  }

  std::string where() const {
    if (!element_) return {};
    return fmt::format("element '{}' item {}: ", element_->name, item_);
  }

 private:
  static bool is_space(std::uint8_t c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }

  Result<double> ascii_value(PlyType t) {
    while (pos_ < bytes_.size() && is_space(bytes_[pos_])) ++pos_;
    if (pos_ == bytes_.size()) return truncated();
    const std::size_t at = pos_;
    while (pos_ < bytes_.size() && !is_space(bytes_[pos_])) ++pos_;
    const char* b = reinterpret_cast<const char*>(bytes_.data() + at);
    const char* e = reinterpret_cast<const char*>(bytes_.data() + pos_);
    const std::string_view token(b, static_cast<std::size_t>(e - b));
    auto bad = [&]() {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{}malformed number '{}'", where(),
                              token.substr(0, std::min<std::size_t>(token.size(), 32))),
                  std::string(name_), static_cast<std::int64_t>(at));
    };
    if (is_float(t)) {
      double v = 0;
      if (b != e && *b == '+') ++b;
      auto [p, ec] = std::from_chars(b, e, v);
      // Out-of-range values are reported as malformed: they cannot be a coordinate.
      if (ec != std::errc() || p != e) return bad();
      return v;
    }
    std::int64_t v = 0;
    if (b != e && *b == '+') ++b;
    auto [p, ec] = std::from_chars(b, e, v);
    if (ec != std::errc() || p != e) return bad();
    std::int64_t lo = 0, hi = 0;
    switch (t) {
      case PlyType::kInt8:
        lo = INT8_MIN, hi = INT8_MAX;
        break;
      case PlyType::kUint8:
        lo = 0, hi = UINT8_MAX;
        break;
      case PlyType::kInt16:
        lo = INT16_MIN, hi = INT16_MAX;
        break;
      case PlyType::kUint16:
        lo = 0, hi = UINT16_MAX;
        break;
      case PlyType::kInt32:
        lo = INT32_MIN, hi = INT32_MAX;
        break;
      default:
        lo = 0, hi = UINT32_MAX;
        break;
    }
    if (v < lo || v > hi) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("{}value {} out of range for its type", where(), v),
                  std::string(name_), static_cast<std::int64_t>(at));
    }
    return static_cast<double>(v);
  }

  std::span<const std::uint8_t> bytes_;
  std::size_t pos_;
  PlyFormat format_;
  std::string_view name_;
  const Element* element_ = nullptr;
  std::uint64_t item_ = 0;
};

// 8-bit color component from a property value of type `t`.
std::uint8_t color_component(double v, PlyType t) {
  if (std::isnan(v)) return 0;
  double c = 0;
  switch (t) {
    case PlyType::kUint16:
    case PlyType::kInt16:
      c = std::clamp(v, 0.0, 65535.0) * 255.0 / 65535.0;
      break;
    case PlyType::kFloat32:
    case PlyType::kFloat64:
      c = std::clamp(v, 0.0, 1.0) * 255.0;
      break;
    default:
      c = std::clamp(v, 0.0, 255.0);
      break;
  }
  return static_cast<std::uint8_t>(std::lround(c));
}

class PlyParser {
 public:
  PlyParser(std::span<const std::uint8_t> bytes, std::string_view name,
            const ImportSettings& settings)
      : bytes_(bytes), name_(name), settings_(settings) {}

  // True when the header reads and declares an element "face" with a count above zero.
  bool declares_faces() {
    if (!read_header()) return false;
    for (const Element& e : elements_)
      if (e.name == "face" && e.count > 0) return true;
    return false;
  }

  Result<VoxelSet> run() {
    VOXDAG_RETURN_IF_ERROR(detail::check_resolution(settings_.resolution, name_));
    VOXDAG_RETURN_IF_ERROR(read_header());
    Cursor cur(bytes_, data_begin_, format_, name_);
    for (const Element& e : elements_) {
      if (e.name == "vertex") return read_vertices(cur, e);
      VOXDAG_RETURN_IF_ERROR(skip_element(cur, e));
    }
    return err(ErrorCode::kCorrupt, "no 'vertex' element in the header", 0);
  }

 private:
  tl::unexpected<Error> err(ErrorCode code, std::string message, std::int64_t offset) const {
    return fail(code, std::move(message), std::string(name_), offset);
  }

  Result<void> read_header() {
    std::size_t pos = 0;
    bool first = true;
    bool have_format = false;
    while (true) {
      const std::size_t line_at = pos;
      const auto* begin = bytes_.data() + pos;
      const auto* nl =
          pos < bytes_.size()
              ? static_cast<const std::uint8_t*>(std::memchr(begin, '\n', bytes_.size() - pos))
              : nullptr;
      if (!nl) {
        if (first) return err(ErrorCode::kBadMagic, "not a PLY file: missing 'ply' line", 0);
        return err(ErrorCode::kTruncated, "header has no end_header line",
                   static_cast<std::int64_t>(line_at));
      }
      std::string_view line(reinterpret_cast<const char*>(begin),
                            static_cast<std::size_t>(nl - begin));
      pos = static_cast<std::size_t>(nl - bytes_.data()) + 1;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      const auto at = static_cast<std::int64_t>(line_at);
      if (first) {
        if (line != "ply")
          return err(ErrorCode::kBadMagic, "not a PLY file: missing 'ply' line", 0);
        first = false;
        continue;
      }
      const auto words = split_words(line);
      if (words.empty()) continue;
      const std::string_view key = words[0];
      if (key == "comment" || key == "obj_info") continue;
      if (key == "end_header") {
        if (!have_format) return err(ErrorCode::kCorrupt, "header has no format line", at);
        data_begin_ = pos;
        return {};
      }
      if (key == "format") {
        if (words.size() != 3) return err(ErrorCode::kCorrupt, "malformed format line", at);
        if (words[1] == "ascii") {
          format_ = PlyFormat::kAscii;
        } else if (words[1] == "binary_little_endian") {
          format_ = PlyFormat::kBinaryLE;
        } else if (words[1] == "binary_big_endian") {
          format_ = PlyFormat::kBinaryBE;
        } else {
          return err(ErrorCode::kUnsupported, fmt::format("unsupported PLY format '{}'", words[1]),
                     at);
        }
        if (words[2] != "1.0" && words[2] != "1") {
          return err(ErrorCode::kUnsupported, fmt::format("unsupported PLY version '{}'", words[2]),
                     at);
        }
        have_format = true;
      } else if (key == "element") {
        if (words.size() != 3) return err(ErrorCode::kCorrupt, "malformed element line", at);
        Element e;
        e.name = std::string(words[1]);
        e.offset = at;
        auto [p, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), e.count);
        if (ec != std::errc() || p != words[2].data() + words[2].size()) {
          return err(ErrorCode::kCorrupt,
                     fmt::format("element '{}' has a malformed count '{}'", e.name, words[2]), at);
        }
        elements_.push_back(std::move(e));
      } else if (key == "property") {
        if (elements_.empty()) return err(ErrorCode::kCorrupt, "property before any element", at);
        Property p;
        if (words.size() == 5 && words[1] == "list") {
          auto ct = parse_type(words[2]);
          auto it = parse_type(words[3]);
          if (!ct || !it || is_float(*ct)) {
            return err(ErrorCode::kCorrupt, fmt::format("malformed list property '{}'", words[4]),
                       at);
          }
          p.list = true;
          p.count_type = *ct;
          p.type = *it;
          p.name = std::string(words[4]);
        } else if (words.size() == 3) {
          auto t = parse_type(words[1]);
          if (!t) {
            return err(ErrorCode::kCorrupt, fmt::format("unknown property type '{}'", words[1]),
                       at);
          }
          p.type = *t;
          p.name = std::string(words[2]);
        } else {
          return err(ErrorCode::kCorrupt, "malformed property line", at);
        }
        elements_.back().props.push_back(std::move(p));
      } else {
        return err(ErrorCode::kCorrupt,
                   fmt::format("unknown header keyword '{}'",
                               key.substr(0, std::min<std::size_t>(key.size(), 32))),
                   at);
      }
    }
  }

  Result<void> skip_element(Cursor& cur, const Element& e) {
    if (e.props.empty()) return {};
    const bool fixed =
        std::none_of(e.props.begin(), e.props.end(), [](const Property& p) { return p.list; });
    if (fixed && format_ != PlyFormat::kAscii) {
      std::size_t stride = 0;
      for (const Property& p : e.props) stride += type_size(p.type);
      if (e.count > cur.remaining() / stride) {
        return err(ErrorCode::kTruncated,
                   fmt::format("element '{}' of {} items needs {} bytes each, past the end of the "
                               "file",
                               e.name, e.count, stride),
                   e.offset);
      }
      return cur.skip(PlyType::kUint8, e.count * stride);
    }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      cur.set_context(&e, i);
      for (const Property& p : e.props) {
        if (auto ok = cur.skip_property(p); !ok) return ok;
      }
    }
    return {};
  }

  Result<VoxelSet> read_vertices(Cursor& cur, const Element& e) {
    auto find = [&](std::string_view n) -> int {
      for (std::size_t i = 0; i < e.props.size(); ++i) {
        if (e.props[i].name == n) return static_cast<int>(i);
      }
      return -1;
    };
    int axis[3] = {find("x"), find("y"), find("z")};
    for (int k = 0; k < 3; ++k) {
      if (axis[k] < 0 || e.props[static_cast<std::size_t>(axis[k])].list) {
        return err(ErrorCode::kCorrupt,
                   fmt::format("element 'vertex' has no scalar property '{}'", "xyz"[k]), e.offset);
      }
    }
    int color[3] = {-1, -1, -1};
    const char* names[3][3] = {{"red", "green", "blue"},
                               {"r", "g", "b"},
                               {"diffuse_red", "diffuse_green", "diffuse_blue"}};
    for (const auto& set : names) {
      int c[3] = {find(set[0]), find(set[1]), find(set[2])};
      if (c[0] >= 0 && c[1] >= 0 && c[2] >= 0 && !e.props[static_cast<std::size_t>(c[0])].list &&
          !e.props[static_cast<std::size_t>(c[1])].list &&
          !e.props[static_cast<std::size_t>(c[2])].list) {
        std::copy(c, c + 3, color);
        break;
      }
    }
    const bool has_color = color[0] >= 0;
    bool float_coords = false;
    for (int k = 0; k < 3; ++k) {
      float_coords |= is_float(e.props[static_cast<std::size_t>(axis[k])].type);
    }

    // Smallest possible encoding of one vertex, to bound the count before allocating.
    std::uint64_t min_item = 0;
    for (const Property& p : e.props) {
      if (format_ == PlyFormat::kAscii) {
        min_item += 2;  // one digit and one separator per value
      } else {
        min_item += type_size(p.list ? p.count_type : p.type);
      }
    }
    const std::uint64_t avail = cur.remaining() + (format_ == PlyFormat::kAscii ? 1 : 0);
    if (e.count > avail / min_item) {
      return err(
          ErrorCode::kTooLarge,
          fmt::format("vertex count {} needs at least {} bytes, the file holds {} after "
                      "the header",
                      e.count, e.count > UINT64_MAX / min_item ? UINT64_MAX : e.count * min_item,
                      cur.remaining()),
          e.offset);
    }
    if (e.count > settings_.max_voxels) {
      return err(ErrorCode::kTooLarge,
                 fmt::format("vertex count {} exceeds the limit {}", e.count, settings_.max_voxels),
                 e.offset);
    }
    VOXDAG_RETURN_IF_ERROR(detail::check_memory_budget(e.count, settings_, name_, e.offset));
    const auto n = static_cast<std::size_t>(e.count);
    std::vector<double> xyz(3 * n);
    std::vector<Rgb8> colors(n, settings_.default_color);
    std::vector<double> values(e.props.size());
    for (std::size_t i = 0; i < n; ++i) {
      cur.set_context(&e, i);
      cur.skip_space();
      const std::size_t item_at = cur.pos();
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& p = e.props[k];
        if (p.list) {
          VOXDAG_RETURN_IF_ERROR(cur.skip_property(p));
          continue;
        }
        auto v = cur.scalar(p.type);
        VOXDAG_RETURN_IF_ERROR(v);
        values[k] = *v;
      }
      for (int k = 0; k < 3; ++k) {
        const double v = values[static_cast<std::size_t>(axis[k])];
        if (!std::isfinite(v)) {
          return err(ErrorCode::kCorrupt,
                     fmt::format("vertex {} has a non-finite {} coordinate", i, "xyz"[k]),
                     static_cast<std::int64_t>(item_at));
        }
        xyz[3 * i + static_cast<std::size_t>(k)] = v;
      }
      if (has_color) {
        Rgb8& c = colors[i];
        c.r = color_component(values[static_cast<std::size_t>(color[0])],
                              e.props[static_cast<std::size_t>(color[0])].type);
        c.g = color_component(values[static_cast<std::size_t>(color[1])],
                              e.props[static_cast<std::size_t>(color[1])].type);
        c.b = color_component(values[static_cast<std::size_t>(color[2])],
                              e.props[static_cast<std::size_t>(color[2])].type);
      }
    }
    return float_coords ? grid_float(xyz, colors) : grid_integer(xyz, colors);
  }

  Result<VoxelSet> grid_integer(const std::vector<double>& xyz, const std::vector<Rgb8>& colors) {
    const std::size_t n = colors.size();
    std::int64_t lo[3] = {INT64_MAX, INT64_MAX, INT64_MAX};
    std::int64_t hi[3] = {INT64_MIN, INT64_MIN, INT64_MIN};
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        const auto v = static_cast<std::int64_t>(xyz[3 * i + static_cast<std::size_t>(k)]);
        lo[k] = std::min(lo[k], v);
        hi[k] = std::max(hi[k], v);
      }
    }
    std::int64_t extent = 1;
    if (n > 0) {
      for (int k = 0; k < 3; ++k) extent = std::max(extent, hi[k] - lo[k] + 1);
    }
    auto levels =
        detail::grid_levels(static_cast<std::uint64_t>(extent), settings_.resolution, name_);
    VOXDAG_RETURN_IF_ERROR(levels);
    VoxelSet out;
    out.levels = *levels;
    out.codes.reserve(n);
    out.colors.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t c[3];
      for (int k = 0; k < 3; ++k) {
        c[k] = static_cast<std::uint32_t>(static_cast<std::int64_t>(xyz[3 * i + std::size_t(k)]) -
                                          lo[k]);
      }
      out.add(c[0], c[1], c[2], colors[i]);
    }
    if (auto ok = out.normalize(DuplicateRule::kAverage); !ok) {
      return tl::unexpected(with_file(ok.error(), name_));
    }
    return out;
  }

  Result<VoxelSet> grid_float(const std::vector<double>& xyz, const std::vector<Rgb8>& colors) {
    const std::size_t n = colors.size();
    const std::uint32_t res = settings_.resolution == 0 ? 1024 : settings_.resolution;
    double lo[3] = {INFINITY, INFINITY, INFINITY};
    double hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], xyz[3 * i + std::size_t(k)]);
        hi[k] = std::max(hi[k], xyz[3 * i + std::size_t(k)]);
      }
    }
    double extent = 0;
    if (n > 0) {
      for (int k = 0; k < 3; ++k) extent = std::max(extent, hi[k] - lo[k]);
    }
    if (!std::isfinite(extent)) {
      return err(ErrorCode::kCorrupt, "point coordinates span more than a double can hold", -1);
    }
    VoxelSet out;
    out.levels = detail::log2_pow2(res);
    out.codes.reserve(n);
    out.colors.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t c[3] = {0, 0, 0};
      if (extent > 0) {
        for (int k = 0; k < 3; ++k) {
          const double f = (xyz[3 * i + std::size_t(k)] - lo[k]) / extent * res;
          c[k] = static_cast<std::uint32_t>(std::min<double>(res - 1, std::floor(f)));
        }
      }
      out.add(c[0], c[1], c[2], colors[i]);
    }
    if (auto ok = out.normalize(DuplicateRule::kAverage); !ok) {
      return tl::unexpected(with_file(ok.error(), name_));
    }
    return out;
  }

  std::span<const std::uint8_t> bytes_;
  std::string_view name_;
  const ImportSettings& settings_;
  PlyFormat format_ = PlyFormat::kAscii;
  std::vector<Element> elements_;
  std::size_t data_begin_ = 0;
};

}  // namespace

Result<VoxelSet> parse_ply(std::span<const std::uint8_t> bytes, std::string_view name,
                           const ImportSettings& settings) {
  return PlyParser(bytes, name, settings).run();
}

bool detail::ply_declares_faces(std::span<const std::uint8_t> bytes) {
  const ImportSettings settings;
  return PlyParser(bytes, {}, settings).declares_faces();
}

}  // namespace voxdag
