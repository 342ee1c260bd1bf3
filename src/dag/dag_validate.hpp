// The two structural checks behind Dag::validate(), over raw arrays (private to the library and
// its tests).
#pragma once

#include "voxdag/dag.hpp"

namespace voxdag {

// True when `p` holds every invariant of a Dag (dag.hpp: Dag::validate). O(words + bricks) with
// O(1) per child pointer, parallel over the nodes of each level in the current TBB arena; extra
// memory about 16 bytes per node of two adjacent levels plus 1.5 bits per word of one level.
// Decides only: false for an empty DAG too (the reference handles that case).
bool dag_structure_holds(const DagParts& p);

// The reference check: the same invariants one node at a time (binary search per pointer,
// single-threaded); kCorrupt naming the first offending word or section, in a fixed order.
Result<void> dag_structure_reference(const DagParts& p);

}  // namespace voxdag
