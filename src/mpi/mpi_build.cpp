// mpi_build: parts over MPI ranks, sub-DAGs merged by a reduction tree (voxdag/mpi_build.hpp).
#include "voxdag/mpi_build.hpp"

#include <mpi.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "color/color_quality.hpp"
#include "mpi/mpi_ranges.hpp"
#include "scene/partition_merge.hpp"
#include "scene/stream_build.hpp"
#include "voxdag/metadata.hpp"
#include "voxdag/process_stats.hpp"

namespace voxdag {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int kTagDag = 1, kTagColors = 2, kTagMeta = 3;
constexpr std::uint64_t kPieceBytes = 3 << 20;  // colors per message: 1 Mi

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Every rank learns whether all succeeded; on failure, the lowest failed rank's error (its
// message broadcast from it), prefixed with its rank. Collective.
Result<void> agree(const Result<void>& mine, int rank, int ranks) {
  const int me = mine ? ranks : rank;
  int first = ranks;
  MPI_Allreduce(&me, &first, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  if (first == ranks) return {};
  std::string text;
  if (!mine) {
    const Error& e = mine.error();
    text = e.file.empty() ? e.message : fmt::format("{}: {}", e.file, e.message);
  }
  std::uint64_t n = text.size();
  MPI_Bcast(&n, 1, MPI_UINT64_T, first, MPI_COMM_WORLD);
  text.resize(n);
  MPI_Bcast(text.data(), static_cast<int>(n), MPI_CHAR, first, MPI_COMM_WORLD);
  const ErrorCode code = mine ? ErrorCode::kIo : mine.error().code;
  return fail(code, fmt::format("MPI rank {} of {} failed: {}", first, ranks, text));
}

// Sends / receives one byte buffer (size first).
void send_bytes(const std::vector<std::uint8_t>& b, int to, int tag) {
  std::uint64_t n = b.size();
  MPI_Send(&n, 1, MPI_UINT64_T, to, tag, MPI_COMM_WORLD);
  for (std::uint64_t at = 0; at < n; at += kPieceBytes) {
    MPI_Send(b.data() + at, static_cast<int>(std::min(kPieceBytes, n - at)), MPI_BYTE, to, tag,
             MPI_COMM_WORLD);
  }
}
std::vector<std::uint8_t> recv_bytes(int from, int tag) {
  std::uint64_t n = 0;
  MPI_Recv(&n, 1, MPI_UINT64_T, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  std::vector<std::uint8_t> b(n);
  for (std::uint64_t at = 0; at < n; at += kPieceBytes) {
    MPI_Recv(b.data() + at, static_cast<int>(std::min(kPieceBytes, n - at)), MPI_BYTE, from, tag,
             MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  }
  return b;
}

// Hash-conses b's nodes after a's (dag_partial.hpp).
Result<DagPartial> merge_two(DagPartial a, const DagPartial& b, IndexVariant index) {
  DagBuildSettings ds;
  ds.index = index;
  auto builder = DagBuilder::create(a.levels, a.chunk_bits, ds);
  VOXDAG_RETURN_IF_ERROR(builder);
  VOXDAG_RETURN_IF_ERROR(builder->add_partial(a));
  a = {};
  VOXDAG_RETURN_IF_ERROR(builder->add_partial(b));
  return builder->take_partial();
}

// The tree: returns on rank 0 the partial of all ranks. Every rank takes part; a rank whose
// merge failed sends an empty message, which its receiver reports.
Result<DagPartial> reduce_tree(DagPartial own, IndexVariant index, int rank, int ranks,
                               MpiBuildStats& stats) {
  Result<void> status;
  for (int step = 1; step < ranks; step *= 2) {
    if (rank % (2 * step) == step) {
      const std::vector<std::uint8_t> b =
          status ? serialize_dag_partial(own) : std::vector<std::uint8_t>();
      stats.dag_bytes_sent += b.size();
      send_bytes(b, rank - step, kTagDag);
      break;
    }
    if (rank % (2 * step) == 0 && rank + step < ranks) {
      const std::vector<std::uint8_t> b = recv_bytes(rank + step, kTagDag);
      stats.dag_bytes_received += b.size();
      if (!status) continue;
      if (b.empty()) {
        status = fail(ErrorCode::kIo, fmt::format("rank {} sent no sub-DAG", rank + step));
        continue;
      }
      auto other = parse_dag_partial(b, 0, fmt::format("sub-DAG of rank {}", rank + step));
      if (!other) {
        status = tl::unexpected(other.error());
        continue;
      }
      auto merged = merge_two(std::move(own), *other, index);
      if (!merged) {
        status = tl::unexpected(merged.error());
        continue;
      }
      own = std::move(*merged);
    }
  }
  VOXDAG_RETURN_IF_ERROR(status);
  return own;
}

// Rank r > 0: its colors to rank 0, in pieces.
void send_colors(const ColorStream& colors, MpiBuildStats& stats) {
  std::uint64_t n = colors.size();
  MPI_Send(&n, 1, MPI_UINT64_T, 0, kTagColors, MPI_COMM_WORLD);
  auto r = colors.for_each_block([&](std::uint64_t, std::span<const Rgb8> c) -> Result<void> {
    for (std::size_t at = 0; at < c.size(); at += kPieceBytes / 3) {
      const std::size_t k = std::min<std::size_t>(kPieceBytes / 3, c.size() - at);
      MPI_Send(c.data() + at, static_cast<int>(3 * k), MPI_BYTE, 0, kTagColors, MPI_COMM_WORLD);
      stats.color_bytes_sent += 3 * k;
    }
    return {};
  });
  if (!r) MPI_Abort(MPI_COMM_WORLD, 1);  // a spilled stream unreadable mid-protocol
}

// What a rank's distributed encoding leaves: on rank 0 the whole payload and the error
// measured over every range; elsewhere nothing.
struct RankEncoding {
  EncodedPayload payload;
  ColorQualityAccumulator quality;
  std::uint64_t total = 0;
};

// Distributed encoding (mpi_ranges.hpp): the ranks' ranges of whole codec blocks from an
// exclusive scan of their color counts, the colors (and, for a geometry-keyed codec, the voxel
// codes, from a Dag of the rank's own sub-DAG) exchanged around the boundaries, each range
// encoded with ColorCodec::encode_range, the error measured per range and summed on rank 0.
// Errors before the encoding are returned (the caller agrees on them); a failing encode_range
// leaves the other ranks in a collective, so it aborts the job after printing its error.
Result<RankEncoding> distributed_encode(const ColorCodec& codec, std::string_view options,
                                        PartContents& part, const BuildSettings& settings, int rank,
                                        int ranks, MpiBuildStats& stats) {
  const auto t0 = Clock::now();
  const double cpu0 = process_cpu_seconds();
  const detail::RangePlan plan =
      detail::plan_ranges(part.colors->size(), codec.range_unit(options), ranks);
  std::optional<Dag> own_dag;
  SlotCodes own_codes;
  Result<void> ok;
  if (codec.capabilities().uses_geometry) {
    DagBuildSettings ds;
    ds.index = settings.index;
    auto b = DagBuilder::create(part.dag.levels, part.dag.chunk_bits, ds);
    if (b) ok = b->add_partial(part.dag);
    auto d = b && ok ? b->finish() : Result<Dag>(tl::unexpected(b ? ok.error() : b.error()));
    if (d) {
      own_dag.emplace(std::move(*d));
      SlotCodes codes = slot_codes_of(*own_dag);
      own_codes = [codes](std::uint64_t f, std::span<std::uint64_t> out) {
        if (codes) codes(f, out);  // an empty part has none (and is never asked)
      };
    } else {
      ok = tl::unexpected(d.error());
    }
  }
  VOXDAG_RETURN_IF_ERROR(agree(ok, rank, ranks));
  detail::RangeTraffic traffic;
  auto range = detail::exchange_ranges(part.colors, own_codes, plan, rank, part.header.levels,
                                       settings.spill_dir, traffic);
  stats.exchange_bytes_sent = traffic.sent;
  Result<void> exchanged = range ? Result<void>{} : Result<void>(tl::unexpected(range.error()));
  VOXDAG_RETURN_IF_ERROR(agree(exchanged, rank, ranks));
  part.colors.reset();  // the range holds what this rank encodes
  StreamEncodeSettings es;
  es.spill_dir = settings.spill_dir;
  es.codes = range->codes;
  es.spill = range->colors->spilled() ||
             (settings.memory_budget &&
              current_rss_bytes() + range->colors->size() > settings.memory_budget);
  RankEncoding out;
  out.total = plan.total;
  es.compare = [&](std::span<const Rgb8> a, std::span<const Rgb8> b) {
    return out.quality.add(a, b);
  };
  const RangeCollective col = detail::mpi_collective(rank, ranks, traffic);
  auto payload = codec.encode_range(range->colors, plan.starts[rank], plan.total, options, es, col);
  if (!payload) {
    const Error& e = payload.error();
    fmt::print(stderr, "voxdag: MPI rank {} of {} failed encoding its colors: {}{}\n", rank, ranks,
               e.file.empty() ? "" : e.file + ": ", e.message);
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  out.payload = std::move(*payload);
  // The error figures of every range, summed on rank 0.
  const std::array<double, 5> mine = out.quality.sums();
  std::vector<double> all(rank == 0 ? 5 * ranks : 0);
  MPI_Gather(mine.data(), 5, MPI_DOUBLE, all.data(), 5, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  if (rank == 0) {
    out.quality = {};
    for (int r = 0; r < ranks; ++r) {
      std::array<double, 5> s;
      std::copy_n(all.begin() + 5 * r, 5, s.begin());
      out.quality.merge(s);
    }
  }
  stats.encode_bytes_sent = traffic.sent;
  stats.encode_bytes_received = traffic.received;
  stats.encode_seconds = seconds_since(t0);
  stats.encode_cpu_seconds = process_cpu_seconds() - cpu0;
  stats.distributed_encoding = true;
  return out;
}

// Rank 0: the merged sub-DAG laid out, with the stitched payload.
Result<VdagContents> contents_of_ranks(DagPartial merged, const BuildSettings& settings,
                                       const PartContents& part, RankEncoding encoded) {
  DagBuildSettings ds;
  ds.index = settings.index;
  ds.threads = settings.threads;
  auto builder = DagBuilder::create(merged.levels, merged.chunk_bits, ds);
  VOXDAG_RETURN_IF_ERROR(builder);
  VOXDAG_RETURN_IF_ERROR(builder->add_partial(merged));
  merged = {};
  auto dag = builder->finish();
  VOXDAG_RETURN_IF_ERROR(dag);
  if (dag->slot_count() != encoded.total)
    return fail(ErrorCode::kCorrupt, fmt::format("merge: the ranks hold {} colors, their DAGs {} "
                                                 "voxels",
                                                 encoded.total, dag->slot_count()));
  VdagMetadata meta = metadata_from_json(nlohmann::json::parse(part.meta_json)["input"].dump());
  return detail::contents_with_payload(std::move(*dag), settings, std::move(meta),
                                       std::move(encoded.payload), encoded.quality, encoded.total);
}

// Rank 0: META's "parts" record, then the file (temporary file + rename).
Result<void> write_output(VdagContents& c, const std::filesystem::path& output,
                          VdagContents* written, nlohmann::json& figures, int ranks,
                          Clock::time_point t1) {
  nlohmann::json m = nlohmann::json::parse(c.metadata_json);
  m["parts"] = {{"count", ranks},   {"engine", "mpi"},
                {"ranks", ranks},   {"merge_seconds", seconds_since(t1)},
                {"parts", figures}, {"merge_peak_rss_bytes", peak_rss_bytes()}};
  c.metadata_json = m.dump();
  VOXDAG_RETURN_IF_ERROR(write_vdag(output, c));
  if (written) *written = std::move(c);
  return {};
}

}  // namespace

Result<MpiBuildStats> mpi_build(const std::filesystem::path& input,
                                const std::filesystem::path& output, const BuildSettings& settings,
                                VdagContents* written) {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (!initialized && MPI_Init(nullptr, nullptr) != MPI_SUCCESS)
    return fail(ErrorCode::kUnsupported, "--mpi: MPI_Init failed");
  struct Finalize {
    bool own;
    ~Finalize() {
      if (own) MPI_Finalize();
    }
  } finalize{!initialized};
  MpiBuildStats stats;
  MPI_Comm_rank(MPI_COMM_WORLD, &stats.rank);
  MPI_Comm_size(MPI_COMM_WORLD, &stats.ranks);
  const int rank = stats.rank, ranks = stats.ranks;
  const auto t0 = Clock::now();

  // 1. This rank's part.
  BuildSettings mine = settings;
  if (rank != 0) mine.progress = {};
  auto part = build_part(input, mine,
                         {static_cast<std::uint32_t>(rank), static_cast<std::uint32_t>(ranks)});
  Result<void> ok = part ? Result<void>{} : Result<void>(tl::unexpected(part.error()));
  if (const char* f = std::getenv("VOXDAG_MPI_FAIL_RANK"); ok && f && std::atoi(f) == rank)
    ok = fail(ErrorCode::kIo, "failing on purpose (VOXDAG_MPI_FAIL_RANK)");
  stats.part_seconds = seconds_since(t0);
  VOXDAG_RETURN_IF_ERROR(agree(ok, rank, ranks));

  // 2. The headers must agree (they do unless the ranks saw different inputs).
  const auto t1 = Clock::now();
  std::vector<std::uint8_t> meta(part->meta_json.begin(), part->meta_json.end());
  PartHeader h = part->header;
  std::vector<PartHeader> headers(rank == 0 ? ranks : 0);
  MPI_Gather(&h, sizeof h, MPI_BYTE, headers.data(), sizeof h, MPI_BYTE, 0, MPI_COMM_WORLD);
  Result<void> checked;
  std::vector<std::string> names;
  for (int r = 0; r < ranks && rank == 0; ++r) names.push_back(fmt::format("rank {}", r));
  if (rank == 0) {
    auto order = detail::check_part_set(headers, names);
    if (!order) checked = tl::unexpected(order.error());
  }
  VOXDAG_RETURN_IF_ERROR(agree(checked, rank, ranks));
  // The parts' figures, gathered on rank 0 for META.
  nlohmann::json figures = nlohmann::json::array();
  for (int r = 1; r < ranks; ++r) {
    if (rank == r) send_bytes(meta, 0, kTagMeta);
    if (rank == 0) {
      const auto b = recv_bytes(r, kTagMeta);
      figures.push_back(nlohmann::json::parse(std::string(b.begin(), b.end()))["part"]);
    }
  }

  // 3. Where the codec cuts the stream into ranges (ColorCodec::range_unit), every rank encodes
  // its range and rank 0 only stitches (distributed_encode); otherwise rank 0 encodes below.
  std::optional<RankEncoding> encoded;
  const CodecSpec spec = parse_codec_spec(settings.codec);
  auto codec = find_codec(spec.name);  // build_part found it
  VOXDAG_RETURN_IF_ERROR(codec);
  const char* central = std::getenv("VOXDAG_MPI_CENTRAL_ENCODE");  // the benchmark's comparator
  if ((*codec)->range_unit(spec.options) > 0 && !(central && std::atoi(central) == 1)) {
    auto e = distributed_encode(**codec, spec.options, *part, settings, rank, ranks, stats);
    Result<void> ok_e = e ? Result<void>{} : Result<void>(tl::unexpected(e.error()));
    VOXDAG_RETURN_IF_ERROR(agree(ok_e, rank, ranks));
    encoded = std::move(*e);
  }

  // 4. The reduction tree over the sub-DAGs.
  auto merged = reduce_tree(std::move(part->dag), settings.index, rank, ranks, stats);
  Result<void> tree = merged ? Result<void>{} : Result<void>(tl::unexpected(merged.error()));
  VOXDAG_RETURN_IF_ERROR(agree(tree, rank, ranks));

  // 5. Rank 0 writes: the stitched payload, or the colors of every rank encoded there.
  Result<void> done;
  if (encoded) {
    if (rank == 0) {
      auto c = contents_of_ranks(std::move(*merged), settings, *part, std::move(*encoded));
      done = c ? write_output(*c, output, written, figures, ranks, t1)
               : Result<void>(tl::unexpected(c.error()));
    }
  } else if (rank != 0) {
    send_colors(*part->colors, stats);
  } else {
    DagBuildSettings ds;
    ds.index = settings.index;
    auto builder = DagBuilder::create(merged->levels, merged->chunk_bits, ds);
    Result<VdagContents> c = builder ? Result<VdagContents>(VdagContents{})
                                     : Result<VdagContents>(tl::unexpected(builder.error()));
    if (builder) {
      if (auto r = builder->add_partial(*merged); !r) c = tl::unexpected(r.error());
    }
    *merged = {};
    // Colors from every rank in order (own first); a failure still drains the senders.
    auto feed = [&](const std::function<Result<void>(std::span<const Rgb8>)>& add) -> Result<void> {
      Result<void> status;
      auto own = part->colors->for_each_block(
          [&](std::uint64_t, std::span<const Rgb8> piece) { return add(piece); });
      if (!own) status = own;
      std::vector<Rgb8> buf(kPieceBytes / 3);
      for (int r = 1; r < ranks; ++r) {
        std::uint64_t n = 0;
        MPI_Recv(&n, 1, MPI_UINT64_T, r, kTagColors, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        for (std::uint64_t at = 0; at < n; at += buf.size()) {
          const std::uint64_t k = std::min<std::uint64_t>(buf.size(), n - at);
          MPI_Recv(buf.data(), static_cast<int>(3 * k), MPI_BYTE, r, kTagColors, MPI_COMM_WORLD,
                   MPI_STATUS_IGNORE);
          stats.color_bytes_received += 3 * k;
          if (status) status = add(std::span<const Rgb8>(buf.data(), k));
        }
      }
      return status;
    };
    MergeSettings ms;
    ms.memory_budget = settings.memory_budget;
    ms.spill_dir = settings.spill_dir;
    ms.threads = settings.threads;
    ms.progress = settings.progress;
    if (c) {
      VdagMetadata input_meta =
          metadata_from_json(nlohmann::json::parse(part->meta_json)["input"].dump());
      figures.insert(figures.begin(), nlohmann::json::parse(part->meta_json)["part"]);
      auto stream = detail::spill_feed(feed, builder->voxel_count(), part->header.levels, ms);
      if (stream) {
        c = detail::contents_of_merge(std::move(*builder), settings, ms, std::move(*stream),
                                      std::move(input_meta));
      } else {
        c = tl::unexpected(stream.error());
      }
    } else {
      (void)feed([](std::span<const Rgb8>) -> Result<void> { return {}; });
    }
    if (c) {
      done = write_output(*c, output, written, figures, ranks, t1);
    } else {
      done = tl::unexpected(c.error());
    }
  }
  stats.merge_seconds = seconds_since(t1);
  VOXDAG_RETURN_IF_ERROR(agree(done, rank, ranks));
  std::uint64_t mine_bytes[3] = {stats.dag_bytes_sent, stats.color_bytes_sent,
                                 stats.encode_bytes_sent},
                total[3] = {};
  MPI_Reduce(mine_bytes, total, 3, MPI_UINT64_T, MPI_SUM, 0, MPI_COMM_WORLD);
  stats.dag_bytes_total = total[0];
  stats.color_bytes_total = total[1];
  stats.encode_bytes_total = total[2];
  stats.cpu_seconds = process_cpu_seconds();
  stats.rank_cpu_seconds.assign(rank == 0 ? ranks : 0, 0.0);
  MPI_Gather(&stats.cpu_seconds, 1, MPI_DOUBLE, stats.rank_cpu_seconds.data(), 1, MPI_DOUBLE, 0,
             MPI_COMM_WORLD);
  stats.rank_encode_cpu_seconds.assign(rank == 0 ? ranks : 0, 0.0);
  MPI_Gather(&stats.encode_cpu_seconds, 1, MPI_DOUBLE, stats.rank_encode_cpu_seconds.data(), 1,
             MPI_DOUBLE, 0, MPI_COMM_WORLD);
  stats.total_seconds = seconds_since(t0);
  stats.peak_rss_bytes = peak_rss_bytes();
  return stats;
}

}  // namespace voxdag
