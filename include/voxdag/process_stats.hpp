// voxdag/process_stats.hpp — what this process has used so far: resident memory now and at its
// peak, CPU time. The one home of these probes (the build's META, the memory budget, the CLI's
// reports, the benchmarks). Linux; each returns 0 where the system does not say.
#pragma once

#include <cstdint>

namespace voxdag {

// Peak resident memory of this process in bytes (getrusage ru_maxrss), 0 when unknown. One
// system call; thread-safe.
std::uint64_t peak_rss_bytes();

// Resident memory of this process now, in bytes (/proc/self/statm), 0 when unknown. Opens and
// reads one small file; thread-safe.
std::uint64_t current_rss_bytes();

// User + system CPU seconds of this process so far (getrusage), 0 when unknown. Thread-safe.
double process_cpu_seconds();

}  // namespace voxdag
