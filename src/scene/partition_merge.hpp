// partition_merge.hpp (private) — the steps of a merge that `voxdag merge` (partition.cpp) and
// the MPI engine (src/mpi/) share: checking a set of part headers, the build settings stored
// in a part, and turning a merged sub-DAG plus the colors in order into .vdag contents.
#pragma once

#include <functional>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "voxdag/metadata.hpp"
#include "voxdag/partition.hpp"

namespace voxdag::detail {

// The BuildSettings a part's META "settings" names (codec, index, resolution, chunk size, blend
// cutoff, up axis); `name` for messages. kCorrupt when it does not parse.
Result<BuildSettings> settings_of_part(const std::string& meta_json, const std::string& name);

// Checks that headers[i] (named names[i], any order) are the parts 0..N-1 of one scene, one
// settings and one version, each once, with chunk ranges that follow each other. Returns the
// order that sorts them by index. kInvalidArgument naming the differing, missing or duplicated
// part; kCorrupt for ranges that do not tile the grid.
Result<std::vector<std::size_t>> check_part_set(std::span<const PartHeader> headers,
                                                std::span<const std::string> names);

// Feeds the merged colors, in stream order, to `add` (one call per piece); returns its errors.
using ColorFeed =
    std::function<Result<void>(const std::function<Result<void>(std::span<const Rgb8>)>& add)>;

// The colors a feed gives, in a temporary file in settings.spill_dir (the MPI engine's colors
// received from the ranks); `expected` colors (kCorrupt naming both counts otherwise). Reports
// progress as stage "merge". Errors: the feed's, kIo, kInterrupted.
Result<std::shared_ptr<const ColorStream>> spill_feed(const ColorFeed& colors,
                                                      std::uint64_t expected, std::uint32_t levels,
                                                      const MergeSettings& settings);

// The .vdag contents of a merged sub-DAG (all parts' partials added in order, see
// dag_partial.hpp) and its colors in stream order (e.g. the parts' COLS borrowed in place):
// the levels above the chunks built, the colors encoded as a single build encodes them
// (finish_contents: the payload to temporary files when the stream is spilled or the budget
// would be passed; a borrowed stream counts as in memory). kCorrupt when the stream's size is not the DAG's voxel count. `meta` holds the
// input entries; "parts" is added by the caller.
Result<VdagContents> contents_of_merge(DagBuilder dag, const BuildSettings& build,
                                       const MergeSettings& settings,
                                       std::shared_ptr<const ColorStream> colors,
                                       VdagMetadata meta);

}  // namespace voxdag::detail
