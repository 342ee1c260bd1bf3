// voxdag/metadata.hpp — the META section of a .vdag (a JSON object) as one typed struct, and its
// conversion to and from JSON (src/format/metadata.cpp, the only place that knows the keys).
//
// Builds fill a VdagMetadata and write to_json(); readers (info, render's up axis, recode, the
// viewer) call metadata_from_json() instead of parsing META themselves. Keys the struct does not
// know, and known keys whose value has an unexpected type, are kept as JSON text in `unknown` and
// written back unchanged, so a file from a newer build survives a recode.
//
// Adding a field: a member here, one take_*() line in metadata_from_json and one put() line in
// to_json (both in src/format/metadata.cpp), and a line in docs/format.md, "META".
//
// Thread safety: plain values; the functions are reentrant. Nothing here fails: text that is not
// a JSON object reads as an empty VdagMetadata.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "voxdag/metrics.hpp"

namespace voxdag {

// Keys of a JSON object that a struct below does not model, each with its value as JSON text.
using UnknownJsonKeys = std::map<std::string, std::string>;

// META "settings": what the build was asked for.
struct MetaSettings {
  std::optional<std::string> index;  // index_variant_name()
  std::optional<bool> mips;          // colors at all levels
  std::optional<std::string> codec;  // the full codec spec ("vbr:threshold=0.03")
  // The auto spec the codec was chosen by ("auto:lossless"); absent when codec was asked for.
  std::optional<std::string> requested_codec;
  std::optional<std::uint64_t> requested_resolution;  // BuildSettings::resolution (0: native)
  UnknownJsonKeys unknown{};
};

// META "memory": a build's memory budget and what went to temporary files.
struct MetaMemory {
  std::uint64_t budget_bytes = 0;          // 0: no budget
  std::uint64_t spilled_bytes = 0;         // stream and payload bytes in temporary files
  std::uint64_t spilled_after_colors = 0;  // stream size when it spilled, 0 if it did not
  UnknownJsonKeys unknown{};
};

// META "color_quality": the error of the stored colors against a reference, as the build (or the
// recode) measured it block by block.
struct MetaColorQuality {
  std::string reference;  // "exact" (the build's colors) or "recoded-from" (the previous file's)
  // mse, PSNRs (infinite, JSON null, when the colors are identical), max errors; nullopt for an
  // empty stream, when only "reference" is written. count is not stored (0 when read).
  std::optional<ColorErrorStats> error;
  double bits_per_color = 0;  // written with `error`
  UnknownJsonKeys unknown{};
};

// META "recoded": the codec a recoded file came from and the spec it went to.
struct MetaRecoded {
  std::string from_codec, to_codec;
  UnknownJsonKeys unknown{};
};

// One candidate of an auto codec spec as measured (META "auto" "candidates"): its spec and either
// the error that refused or pruned it, or its payload bytes, bits per color, RGB-PSNR against the
// exact colors (infinite, JSON null, when lossless) and whether it met the request.
struct MetaAutoCandidate {
  std::string spec;
  std::optional<std::string> error;  // set: the other figures are not written
  std::uint64_t bytes = 0;
  double bits_per_color = 0;
  double rgb_psnr = 0;
  bool meets = false;
  UnknownJsonKeys unknown{};
};

// META "auto": how an auto codec spec chose (docs/codecs.md, "auto").
struct MetaAuto {
  std::string request;  // "psnr=38.5" or "lossless"
  std::string chosen;   // the spec chosen (= settings.codec)
  std::vector<MetaAutoCandidate> candidates;
  UnknownJsonKeys unknown{};
};

// The whole META object. Every member is optional in the file (a hand-written "{}" is valid);
// empty maps and vectors are not written.
struct VdagMetadata {
  std::optional<std::string> source;     // the input's file name
  std::optional<std::string> generator;  // "voxdag 0.1.0"
  std::optional<std::uint64_t> resolution, voxel_count, node_count, color_count;
  std::optional<MetaSettings> settings;
  // The scene's up axis (0 x, 1 y, 2 z; up_axis.hpp), written as "x", "y" or "z". A value that
  // is none of these stays in unknown["up_axis"] (metadata_up_axis reports it).
  std::optional<std::uint32_t> up_axis;
  std::map<std::string, double> seconds;  // stage -> seconds: import, load, bin, voxelize, ...
  std::optional<std::uint64_t> peak_rss_bytes;                // getrusage at the end of the build
  std::map<std::string, std::uint64_t> peak_rss_bytes_after;  // stage -> peak RSS after it
  std::optional<MetaMemory> memory;
  std::optional<MetaColorQuality> color_quality;
  std::optional<MetaAuto> auto_choice;  // key "auto": set when settings.codec was chosen by auto
  std::vector<std::string> warnings;    // what the mesh loader worked around
  // Mesh builds.
  std::optional<std::uint64_t> chunk_size, triangle_chunk_pairs;
  std::optional<double> blend_cutoff;  // VoxelizeSettings::blend_cutoff (a float, widened)
  std::optional<MetaRecoded> recoded;  // set by Scene::recode
  UnknownJsonKeys unknown{};             // every other key, written back as it came
};

// Reads META text. Never fails: anything but a JSON object gives an empty VdagMetadata. O(size).
VdagMetadata metadata_from_json(std::string_view json);

// The JSON object text of `meta` (compact, keys sorted, as nlohmann::json::dump() writes it): the
// bytes a build has always written for the same values. O(size), allocates the text.
std::string to_json(const VdagMetadata& meta);

}  // namespace voxdag
