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

}  // namespace

Result<VoxelSet> parse_binvox(std::span<const std::uint8_t> bytes, std::string_view name,
                              const ImportSettings& settings) {
  const std::string file(name);
  VOXDAG_RETURN_IF_ERROR(detail::check_resolution(settings.resolution, name));
  // Header lines.
  std::size_t pos = 0;
  bool first = true;
  bool have_dim = false;
  std::uint64_t dim[3] = {0, 0, 0};
  std::int64_t dim_at = -1;
  std::size_t data_begin = 0;
  bool have_data = false;
  while (!have_data) {
    const std::size_t line_at = pos;
    const auto* nl = pos < bytes.size() ? static_cast<const std::uint8_t*>(std::memchr(
                                              bytes.data() + pos, '\n', bytes.size() - pos))
                                        : nullptr;
    if (first && !nl) {
      return fail(ErrorCode::kBadMagic, "not a binvox file: missing '#binvox' line", file, 0);
    }
    const std::size_t line_end = nl ? static_cast<std::size_t>(nl - bytes.data()) : bytes.size();
    std::string_view line(reinterpret_cast<const char*>(bytes.data() + pos), line_end - pos);
    const auto at = static_cast<std::int64_t>(line_at);
    if (first) {
      const auto w = words(trim(line));
      if (w.empty() || w[0] != "#binvox") {
        return fail(ErrorCode::kBadMagic, "not a binvox file: missing '#binvox' line", file, 0);
      }
      if (w.size() != 2 || w[1] != "1") {
        return fail(ErrorCode::kUnsupported,
                    fmt::format("unsupported binvox version line '{}'",
                                line.substr(0, std::min<std::size_t>(line.size(), 32))),
                    file, 0);
      }
      first = false;
      pos = line_end + 1;
      continue;
    }
    if (!nl && trim(line) != "data") {
      return fail(ErrorCode::kTruncated, "header has no 'data' line", file, at);
    }
    pos = nl ? line_end + 1 : bytes.size();
    if (const auto hash = line.find('#'); hash != std::string_view::npos) {
      line = line.substr(0, hash);
    }
    const auto w = words(trim(line));
    if (w.empty()) continue;
    if (w[0] == "data" && w.size() == 1) {
      have_data = true;
      data_begin = pos;
    } else if (w[0] == "dim" && w.size() == 4) {
      for (int k = 0; k < 3; ++k) {
        if (!parse_u64(w[static_cast<std::size_t>(k) + 1], dim[k])) {
          return fail(ErrorCode::kCorrupt, "malformed dim line", file, at);
        }
      }
      have_dim = true;
      dim_at = at;
    } else if (w[0] == "translate" && w.size() == 4) {
      double v = 0;
      for (int k = 1; k < 4; ++k) {
        if (!parse_double(w[static_cast<std::size_t>(k)], v)) {
          return fail(ErrorCode::kCorrupt, "malformed translate line", file, at);
        }
      }
    } else if (w[0] == "scale" && w.size() == 2) {
      double v = 0;
      if (!parse_double(w[1], v))
        return fail(ErrorCode::kCorrupt, "malformed scale line", file, at);
    } else {
      return fail(ErrorCode::kCorrupt,
                  fmt::format("unknown header line '{}'",
                              trim(line).substr(0, std::min<std::size_t>(trim(line).size(), 32))),
                  file, at);
    }
  }
  if (!have_dim) return fail(ErrorCode::kCorrupt, "header has no dim line", file, 0);
  if (dim[0] != dim[1] || dim[1] != dim[2]) {
    return fail(ErrorCode::kUnsupported,
                fmt::format("dims {} {} {} are not equal", dim[0], dim[1], dim[2]), file, dim_at);
  }
  const std::uint64_t d = dim[0];
  if (d == 0) return fail(ErrorCode::kCorrupt, "dim 0 has no voxels", file, dim_at);
  if (d > (std::uint64_t{1} << kMaxLevels)) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("dim {} exceeds the largest grid 2^{}", d, kMaxLevels), file, dim_at);
  }
  auto levels = detail::grid_levels(d, settings.resolution, name);
  VOXDAG_RETURN_IF_ERROR(levels);

  // Runs. A first pass validates and counts, so the voxel arrays are allocated once and only
  // when the whole file is sound.
  const std::uint64_t total = d * d * d;
  std::uint64_t index = 0;
  std::uint64_t filled = 0;
  std::size_t p = data_begin;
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
  if (filled > settings.max_voxels) {
    return fail(ErrorCode::kTooLarge,
                fmt::format("{} filled voxels exceed the limit {}", filled, settings.max_voxels),
                file, static_cast<std::int64_t>(data_begin));
  }
  VOXDAG_RETURN_IF_ERROR(
      detail::check_memory_budget(filled, settings, file, static_cast<std::int64_t>(data_begin)));

  VoxelSet out;
  out.levels = *levels;
  out.codes.reserve(static_cast<std::size_t>(filled));
  out.colors.reserve(static_cast<std::size_t>(filled));
  // index = x * d * d + z * d + y: y fastest, then z, then x.
  std::uint64_t x = 0, y = 0, z = 0;
  for (std::size_t q = data_begin; q + 1 < bytes.size(); q += 2) {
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
              static_cast<std::uint32_t>(z), settings.default_color);
      if (++y == d) {
        y = 0;
        if (++z == d) {
          z = 0;
          ++x;
        }
      }
    }
  }
  if (auto ok = out.normalize(DuplicateRule::kLast); !ok) {
    return tl::unexpected(with_file(ok.error(), name));
  }
  return out;
}

}  // namespace voxdag
