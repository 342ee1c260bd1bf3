// Distributed encoding under MPI: plan, boundary exchange, collective (mpi_ranges.hpp).
#include "mpi/mpi_ranges.hpp"

#include <mpi.h>

#include <algorithm>
#include <cstring>

namespace voxdag::detail {
namespace {

constexpr int kTagRange = 11, kTagGather = 12;
constexpr std::uint64_t kPiece = 1 << 30;  // bytes per MPI message (an int count)

void send_all(const std::uint8_t* p, std::uint64_t n, int to, int tag) {
  MPI_Send(&n, 1, MPI_UINT64_T, to, tag, MPI_COMM_WORLD);
  for (std::uint64_t at = 0; at < n; at += kPiece)
    MPI_Send(p + at, static_cast<int>(std::min(kPiece, n - at)), MPI_BYTE, to, tag, MPI_COMM_WORLD);
}
std::vector<std::uint8_t> recv_all(int from, int tag) {
  std::uint64_t n = 0;
  MPI_Recv(&n, 1, MPI_UINT64_T, from, tag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  std::vector<std::uint8_t> b(n);
  for (std::uint64_t at = 0; at < n; at += kPiece)
    MPI_Recv(b.data() + at, static_cast<int>(std::min(kPiece, n - at)), MPI_BYTE, from, tag,
             MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return b;
}

}  // namespace

RangePlan plan_ranges(std::uint64_t own_colors, std::uint64_t unit, int ranks) {
  std::vector<std::uint64_t> counts(ranks);
  MPI_Allgather(&own_colors, 1, MPI_UINT64_T, counts.data(), 1, MPI_UINT64_T, MPI_COMM_WORLD);
  RangePlan p;
  p.offsets.assign(ranks + 1, 0);
  for (int r = 0; r < ranks; ++r) p.offsets[r + 1] = p.offsets[r] + counts[r];
  p.total = p.offsets[ranks];
  p.starts.resize(ranks + 1);
  for (int r = 0; r <= ranks; ++r)
    p.starts[r] = std::min(p.total, (p.offsets[r] + unit - 1) / unit * unit);
  p.starts[ranks] = p.total;
  return p;
}

Result<RangeColors> exchange_ranges(std::shared_ptr<const ColorStream> own, SlotCodes own_codes,
                                    const RangePlan& plan, int rank, std::uint32_t levels,
                                    const std::filesystem::path& spill_dir, RangeTraffic& traffic) {
  const int ranks = static_cast<int>(plan.starts.size()) - 1;
  const std::uint64_t off = plan.offsets[rank], end = plan.offsets[rank + 1];
  const std::uint64_t lo = plan.starts[rank], hi = plan.starts[rank + 1];
  const bool with_codes = static_cast<bool>(own_codes);
  // Sends first (non-blocking: the messages are small), then receives in rank order.
  std::vector<std::vector<std::uint8_t>> out;
  std::vector<MPI_Request> requests;
  Result<void> status;
  out.reserve(2 * ranks);
  for (int q = 0; q < ranks; ++q) {
    const std::uint64_t a = std::max(off, plan.starts[q]), b = std::min(end, plan.starts[q + 1]);
    if (q == rank || a >= b) continue;
    std::vector<Rgb8> c(b - a);
    if (auto r = own->read(a - off, c); !r && status) status = r;
    std::vector<std::uint8_t> m(3 * c.size() + (with_codes ? 8 * c.size() : 0));
    std::memcpy(m.data(), c.data(), 3 * c.size());
    if (with_codes) {
      std::vector<std::uint64_t> k(c.size());
      own_codes(a - off, k);
      std::memcpy(m.data() + 3 * c.size(), k.data(), 8 * k.size());
    }
    traffic.sent += m.size();
    out.push_back(std::move(m));
    requests.emplace_back();
    MPI_Isend(out.back().data(), static_cast<int>(out.back().size()), MPI_BYTE, q, kTagRange,
              MPI_COMM_WORLD, &requests.back());
  }
  ColorStreamBuilder range(levels, false);
  if (own->spilled())
    if (auto r = range.spill(spill_dir); !r && status) status = r;
  // Own colors in [lo, hi).
  if (lo < end && status) {
    auto r = own->for_each_block([&](std::uint64_t first, std::span<const Rgb8> c) -> Result<void> {
      const std::uint64_t a = std::max(off + first, lo), b = std::min(off + first + c.size(), hi);
      if (a >= b) return {};
      return range.add({}, c.subspan(a - off - first, b - a));
    });
    if (!r) status = r;
  }
  std::vector<std::uint64_t> tail_codes;
  for (int q = 0; q < ranks; ++q) {
    const std::uint64_t a = std::max(plan.offsets[q], lo), b = std::min(plan.offsets[q + 1], hi);
    if (q == rank || a >= b) continue;
    const std::uint64_t n = b - a;
    std::vector<std::uint8_t> m(3 * n + (with_codes ? 8 * n : 0));
    MPI_Recv(m.data(), static_cast<int>(m.size()), MPI_BYTE, q, kTagRange, MPI_COMM_WORLD,
             MPI_STATUS_IGNORE);
    traffic.received += m.size();
    std::vector<Rgb8> c(n);
    std::memcpy(c.data(), m.data(), 3 * n);
    if (status)
      if (auto r = range.add({}, c); !r) status = r;
    if (with_codes) {
      const std::size_t at = tail_codes.size();
      tail_codes.resize(at + n);
      std::memcpy(tail_codes.data() + at, m.data() + 3 * n, 8 * n);
    }
  }
  MPI_Waitall(static_cast<int>(requests.size()), requests.data(), MPI_STATUSES_IGNORE);
  VOXDAG_RETURN_IF_ERROR(status);
  auto s = range.finish_stream();
  VOXDAG_RETURN_IF_ERROR(s);
  RangeColors rc;
  rc.colors = std::make_shared<const ColorStream>(std::move(*s));
  if (with_codes) {
    // Slots of the range: own slots (lo - off + f) below `end`, then the received codes.
    auto tail = std::make_shared<const std::vector<std::uint64_t>>(std::move(tail_codes));
    rc.codes = [own_codes, tail, lo, off, end](std::uint64_t f, std::span<std::uint64_t> out) {
      const std::uint64_t g = lo + f;
      const std::uint64_t mine = g < end ? std::min<std::uint64_t>(out.size(), end - g) : 0;
      if (mine) own_codes(g - off, out.first(mine));
      if (mine < out.size()) {
        const std::uint64_t t = g + mine - end;
        std::copy_n(tail->begin() + t, out.size() - mine, out.begin() + mine);
      }
    };
  }
  return rc;
}

RangeCollective mpi_collective(int rank, int ranks, RangeTraffic& traffic) {
  RangeCollective c;
  c.root = rank == 0;
  c.gather =
      [rank, ranks, &traffic](
          std::vector<std::uint8_t> mine,
          const std::function<Result<void>(int, std::vector<std::uint8_t>)>& sink) -> Result<void> {
    if (rank != 0) {
      traffic.sent += mine.size() + 8;
      send_all(mine.data(), mine.size(), 0, kTagGather);
      return {};
    }
    Result<void> status = sink(0, std::move(mine));
    for (int q = 1; q < ranks; ++q) {
      std::vector<std::uint8_t> b = recv_all(q, kTagGather);
      traffic.received += b.size() + 8;
      if (status) status = sink(q, std::move(b));
    }
    return status;
  };
  c.broadcast = [rank, ranks, &traffic](std::vector<std::uint8_t>& b) {
    std::uint64_t n = b.size();
    MPI_Bcast(&n, 1, MPI_UINT64_T, 0, MPI_COMM_WORLD);
    b.resize(n);
    for (std::uint64_t at = 0; at < n; at += kPiece)
      MPI_Bcast(b.data() + at, static_cast<int>(std::min(kPiece, n - at)), MPI_BYTE, 0,
                MPI_COMM_WORLD);
    if (rank == 0)
      traffic.sent += (n + 8) * (ranks - 1);
    else
      traffic.received += n + 8;
  };
  c.sum = [ranks, &traffic](double x) {
    double s = 0;
    MPI_Allreduce(&x, &s, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    traffic.sent += 8;
    traffic.received += 8;
    (void)ranks;
    return s;
  };
  return c;
}

}  // namespace voxdag::detail
