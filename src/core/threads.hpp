// threads.hpp (private) — the thread bound of a settings struct (`threads`, 0 = all cores) as a
// scoped TBB arena, the one way the library bounds its parallel work: nothing process-wide
// (tbb::global_control) is changed, so concurrent calls with other bounds do not interfere.
#pragma once

#include <tbb/task_arena.h>

namespace voxdag::detail {

// Runs f() and returns its result: directly when threads is 0, else inside a task arena of
// `threads` slots, so that every TBB algorithm f runs (and the arenas it creates with the same
// bound) uses at most that many threads. Allocates the arena (a few KiB) when threads > 0.
template <class F>
auto with_thread_bound(unsigned threads, F&& f) -> decltype(f()) {
  if (threads == 0) return f();
  tbb::task_arena arena(static_cast<int>(threads));
  return arena.execute(f);
}

// The thread bound of the calling context: the current arena's concurrency (the `threads` of
// with_thread_bound, or all cores outside one).
inline int current_thread_bound() {
  return tbb::this_task_arena::max_concurrency();
}

}  // namespace voxdag::detail
