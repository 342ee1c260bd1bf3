// binvox reader (version 1). Rules in docs/import.md.
//
// Header: "#binvox 1", then lines "dim D D D", "translate x y z", "scale s" in any order, with
// '#' comments and blank lines, ended by "data". Then (value, count) byte pairs run-length coding
// the D^3 cells in the order index = x * D * D + z * D + y.
#include <charconv>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "import/import_util.hpp"
#include "voxdag/import.hpp"

namespace voxdag {
namespace {

std::string_view trim(std::string_view s) {
  auto space = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  while (!s.empty() && space(s.front())) s.remove_prefix(1);
  while (!s.empty() && space(s.back())) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_u64(std::string_view s, std::uint64_t& v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && p == s.data() + s.size() && !s.empty();
}

bool parse_double(std::string_view s, double& v) {
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, v);
  return ec == std::errc() && p == e && b != e;
}

// The header's facts the data needs.
struct BinvoxHeader {
  std::uint64_t dim = 0;       // the grid's side (dims checked equal)
  std::int64_t dim_at = -1;    // byte offset of the dim line
  std::size_t data_begin = 0;  // first byte of the runs
};

// One header line: [begin, end) without its '\n'; `next` the offset after it.
struct HeaderLine {
  std::string_view text;
  std::size_t begin = 0, next = 0;
  bool has_newline = false;
};

HeaderLine line_at(std::span<const std::uint8_t> bytes, std::size_t pos) {
  const auto* nl = pos < bytes.size() ? static_cast<const std::uint8_t*>(std::memchr(
                                            bytes.data() + pos, '\n', bytes.size() - pos))
                                      : nullptr;
  const std::size_t end = nl ? static_cast<std::size_t>(nl - bytes.data()) : bytes.size();
  return {std::string_view(reinterpret_cast<const char*>(bytes.data() + pos), end - pos), pos,
          nl ? end + 1 : bytes.size(), nl != nullptr};
}

// The "#binvox 1" line. kBadMagic, kUnsupported for another version.
Result<void> check_magic(const HeaderLine& line, const std::string& file) {
  const auto w = words(trim(line.text));
  if (!line.has_newline || w.empty() || w[0] != "#binvox") {
    return fail(ErrorCode::kBadMagic, "not a binvox file: missing '#binvox' line", file, 0);
  }
  if (w.size() != 2 || w[1] != "1") {
    return fail(ErrorCode::kUnsupported,
                fmt::format("unsupported binvox version line '{}'",
                            line.text.substr(0, std::min<std::size_t>(line.text.size(), 32))),
                file, 0);
  }
  return {};
}

// The lines after the magic, up to and including "data": dim (required), translate and scale
// (checked, unused), comments and blank lines. kCorrupt, kTruncated without a data line.
Result<BinvoxHeader> read_header(std::span<const std::uint8_t> bytes, const std::string& file) {
  HeaderLine line = line_at(bytes, 0);
  VOXDAG_RETURN_IF_ERROR(check_magic(line, file));
  BinvoxHeader h;
  std::uint64_t dim[3] = {0, 0, 0};
  for (;;) {
    line = line_at(bytes, line.next);
    const auto at = static_cast<std::int64_t>(line.begin);
    if (!line.has_newline && trim(line.text) != "data") {
      return fail(ErrorCode::kTruncated, "header has no 'data' line", file, at);
    }
    std::string_view text = line.text.substr(0, line.text.find('#'));
    const auto w = words(trim(text));
    if (w.empty()) continue;
    if (w[0] == "data" && w.size() == 1) {
      h.data_begin = line.next;
      break;
    }
    if (w[0] == "dim" && w.size() == 4) {
      for (int k = 0; k < 3; ++k) {
        if (!parse_u64(w[static_cast<std::size_t>(k) + 1], dim[k])) {
          return fail(ErrorCode::kCorrupt, "malformed dim line", file, at);
        }
      }
      h.dim_at = at;
    } else if (w[0] == "translate" && w.size() == 4) {
      double v = 0;
      for (int k = 1; k < 4; ++k) {
        if (!parse_double(w[static_cast<std::size_t>(k)], v)) {
          return fail(ErrorCode::kCorrupt, "malformed translate line", file, at);
        }
      }
    } else if (w[0] == "scale" && w.size() == 2) {
      double v = 0;
      if (!parse_double(w[1], v)) {
        return fail(ErrorCode::kCorrupt, "malformed scale line", file, at);
      }
    } else {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("unknown header line '{}'",
                              trim(text).substr(0, std::min<std::size_t>(trim(text).size(), 32))),
                  file, at);
    }
  }
  if (h.dim_at < 0) return fail(ErrorCode::kCorrupt, "header has no dim line", file, 0);
  if (dim[0] != dim[1] || dim[1] != dim[2]) {
    return fail(ErrorCode::kUnsupported,
                fmt::format("dims {} {} {} are not equal", dim[0], dim[1], dim[2]), file, h.dim_at);
  }
  h.dim = dim[0];
  if (h.dim == 0) return fail(ErrorCode::kCorrupt, "dim 0 has no voxels", file, h.dim_at);
  if (h.dim > (std::uint64_t{1} << kMaxLevels)) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("dim {} exceeds the largest grid 2^{}", h.dim, kMaxLevels), file,
                h.dim_at);
  }
  return h;
}

// Validates the (value, count) runs against the dim^3 cells and counts the filled ones, so the
// voxel arrays are allocated once and only when the whole file is sound. kCorrupt, kTruncated.
Result<std::uint64_t> count_filled(std::span<const std::uint8_t> bytes, const BinvoxHeader& h,
                                   const std::string& file) {
  const std::uint64_t total = h.dim * h.dim * h.dim;
  std::uint64_t index = 0;
  std::uint64_t filled = 0;
  std::size_t p = h.data_begin;
  for (; p + 1 < bytes.size() && index < total; p += 2) {
    const std::uint8_t value = bytes[p];
    const std::uint8_t count = bytes[p + 1];
    if (value > 1) {
      return fail(ErrorCode::kCorrupt, fmt::format("run value {} is not 0 or 1", value), file,
                  static_cast<std::int64_t>(p));
    }
    if (count == 0) {
      return fail(ErrorCode::kCorrupt, "zero run length", file, static_cast<std::int64_t>(p + 1));
    }
    if (count > total - index) {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("run lengths sum past the {} voxels of the grid", total), file,
                  static_cast<std::int64_t>(p));
    }
    index += count;
    if (value) filled += count;
  }
  if (index < total) {
    return fail(ErrorCode::kTruncated, fmt::format("data ends after {} of {} voxels", index, total),
                file, static_cast<std::int64_t>(p));
  }
  if (p + 1 < bytes.size()) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("run lengths sum past the {} voxels of the grid", total), file,
                static_cast<std::int64_t>(p));
  }
  return filled;
}

// Adds the filled cells of validated runs to `out`, in the file's order
// index = x * d * d + z * d + y (y fastest, then z, then x).
void expand_runs(std::span<const std::uint8_t> bytes, const BinvoxHeader& h, Rgb8 color,
                 VoxelSet& out) {
  const std::uint64_t d = h.dim;
  std::uint64_t x = 0, y = 0, z = 0;
  for (std::size_t q = h.data_begin; q + 1 < bytes.size(); q += 2) {
    const std::uint8_t value = bytes[q];
    std::uint64_t count = bytes[q + 1];
    if (!value) {
      // Advance (x, z, y) by `count` cells without visiting them.
      std::uint64_t i = x * d * d + z * d + y + count;
      x = i / (d * d);
      z = (i / d) % d;
      y = i % d;
      continue;
    }
    for (; count > 0; --count) {
      out.add(static_cast<std::uint32_t>(x), static_cast<std::uint32_t>(y),
              static_cast<std::uint32_t>(z), color);
      if (++y == d) {
        y = 0;
        if (++z == d) {
          z = 0;
          ++x;
        }
      }
    }
  }
}

}  // namespace

Result<VoxelSet> parse_binvox(std::span<const std::uint8_t> bytes, std::string_view name,
                              const ImportSettings& settings) {
  const std::string file(name);
  VOXDAG_RETURN_IF_ERROR(detail::check_resolution(settings.resolution, name));
  VOXDAG_ASSIGN_OR_RETURN(const BinvoxHeader header, read_header(bytes, file));
  VOXDAG_ASSIGN_OR_RETURN(const std::uint32_t levels,
                          detail::grid_levels(header.dim, settings.resolution, name));
  VOXDAG_ASSIGN_OR_RETURN(const std::uint64_t filled, count_filled(bytes, header, file));
  const auto data_at = static_cast<std::int64_t>(header.data_begin);
  if (filled > settings.max_voxels) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("{} filled voxels exceed the limit {}", filled, settings.max_voxels),
                file, data_at);
  }
  VOXDAG_RETURN_IF_ERROR(detail::check_memory_budget(filled, settings, file, data_at));
  VoxelSet out;
  out.levels = levels;
  out.codes.reserve(static_cast<std::size_t>(filled));
  out.colors.reserve(static_cast<std::size_t>(filled));
  expand_runs(bytes, header, settings.default_color, out);
  if (auto ok = out.normalize(DuplicateRule::kLast); !ok) {
    return tl::unexpected(with_file(ok.error(), name));
  }
  return out;
}

}  // namespace voxdag
