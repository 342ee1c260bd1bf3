// build --part, build --mpi and merge: the CLI over voxdag/partition.hpp (and src/mpi/).
#include <cstdlib>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "progress_bar.hpp"
#include "voxdag/partition.hpp"
#ifdef VOXDAG_HAVE_MPI
#include "voxdag/mpi_build.hpp"
#endif

namespace voxdag::cli {

int run_build_part(const GlobalOptions& g, const BuildOptions& o) {
  if (int c = check_output(o.output, "build --part -o", {".vdagp"}); c != 0) return c;
  auto part = parse_part_id(o.part);
  if (!part) return report_error(part.error());
  BuildSettings settings = o.settings;
  ProgressBar bar(!g.quiet);
  settings.progress = bar.callback();
  if (settings.spill_dir.empty())
    settings.spill_dir = std::filesystem::absolute(o.output).parent_path();
  auto contents = build_part(o.inputs[0], settings, *part);
  if (!contents) {
    bar.finish();
    return report_error(contents.error());
  }
  auto w = write_part(o.output, *contents);
  bar.finish();
  if (!w) return report_error(w.error());
  const PartHeader& h = contents->header;
  if (o.json) {
    auto j = nlohmann::json::parse(contents->meta_json)["part"];
    j["file"] = o.output;
    fmt::print("{}\n", j.dump());
  } else if (!g.quiet) {
    fmt::print("{}: part {}/{}, chunks [{}, {}), {} voxels\n", o.output, h.part.index, h.part.count,
               h.chunk_first, h.chunk_end, h.voxel_count);
  }
  return 0;
}

int run_merge(const GlobalOptions& g, const MergeOptions& o) {
  if (int c = check_output(o.output, "merge -o", {".vdag"}); c != 0) return c;
  MergeSettings settings;
  settings.memory_budget = o.memory_budget;
  settings.threads = o.threads;
  settings.spill_dir = o.spill_dir.empty() ? std::filesystem::absolute(o.output).parent_path()
                                           : std::filesystem::path(o.spill_dir);
  ProgressBar bar(!g.quiet);
  settings.progress = bar.callback();
  std::vector<PartFile> parts;
  for (const std::string& p : o.parts) {
    auto f = PartFile::open(p);
    if (!f) return report_error(f.error());
    parts.push_back(std::move(*f));
  }
  auto contents = merge_parts(std::move(parts), settings);
  if (!contents) {
    bar.finish();
    return report_error(contents.error());
  }
  auto w = write_vdag(o.output, *contents);
  bar.finish();
  if (!w) return report_error(w.error());
  print_built(o.json, o.output, *contents);
  return 0;
}

int run_build_mpi(const GlobalOptions& g, const BuildOptions& o) {
#ifdef VOXDAG_HAVE_MPI
  if (int c = check_output(o.output, "build --mpi -o", {".vdag"}); c != 0) return c;
  BuildSettings settings = o.settings;
  if (settings.spill_dir.empty())
    settings.spill_dir = std::filesystem::absolute(o.output).parent_path();
  // Every rank gets the same result; rank 0 (mpirun's environment says which) prints it.
  const char* env = std::getenv("OMPI_COMM_WORLD_RANK");
  const bool root = !env || std::atoi(env) == 0;
  ProgressBar bar(!g.quiet && root);
  settings.progress = bar.callback();
  VdagContents written;
  auto stats = mpi_build(o.inputs[0], o.output, settings, &written);
  bar.finish();
  if (!stats) return root ? report_error(stats.error()) : 1;
  if (stats->rank != 0) return 0;
  if (o.json) {
    auto j = nlohmann::json::parse(scene_info_json(written));
    j["file"] = o.output;
    j["mpi"] = {{"ranks", stats->ranks},
                {"dag_bytes_exchanged", stats->dag_bytes_total},
                {"color_bytes_to_rank0", stats->color_bytes_total},
                {"part_seconds_rank0", stats->part_seconds},
                {"merge_seconds", stats->merge_seconds},
                {"total_seconds", stats->total_seconds},
                {"peak_rss_bytes_rank0", stats->peak_rss_bytes},
                {"distributed_encoding", stats->distributed_encoding},
                {"encode_bytes_exchanged", stats->encode_bytes_total},
                {"encode_seconds_rank0", stats->encode_seconds},
                {"encode_cpu_seconds_rank0", stats->encode_cpu_seconds},
                {"cpu_seconds_per_rank", stats->rank_cpu_seconds},
                {"encode_cpu_seconds_per_rank", stats->rank_encode_cpu_seconds}};
    fmt::print("{}\n", j.dump());
  } else {
    print_built(false, o.output, written);
    if (!g.quiet)
      fmt::print(
          "mpi: {} ranks, {} bytes of sub-DAGs, {} bytes of colors and {} bytes of the "
          "{} encoding exchanged, {:.2f} s\n",
          stats->ranks, stats->dag_bytes_total, stats->color_bytes_total, stats->encode_bytes_total,
          stats->distributed_encoding ? "distributed" : "central", stats->total_seconds);
  }
  return 0;
#else
  (void)g;
  (void)o;
  return usage_error(
      "--mpi: this voxdag was built without MPI (install libopenmpi-dev and reconfigure: the "
      "VOXDAG_MPI component is on when CMake finds MPI); build parts with --part I/N instead");
#endif
}

}  // namespace voxdag::cli
