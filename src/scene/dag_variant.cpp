// set_dag_variant: which DAG form a .vdag stores (issue 15).
#include "voxdag/scene.hpp"

namespace voxdag {

Result<void> set_dag_variant(VdagContents& contents, DagVariant variant) {
  if (variant == DagVariant::kSvdag) {
    contents.variant.reset();
    return {};
  }
  auto packed = PackedDag::from_dag(contents.dag, {.mirrors = variant == DagVariant::kSsvdag});
  VOXDAG_RETURN_IF_ERROR(packed);
  contents.variant = std::make_shared<const PackedDag>(std::move(*packed));
  return {};
}

}  // namespace voxdag
