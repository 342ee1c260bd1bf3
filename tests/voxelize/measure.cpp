// voxelize_measure MODEL RESOLUTION [THREADS]: loads and voxelizes one model, printing the
// triangle count, voxel count and the seconds each stage took (not a test; used for the figures
// in docs/voxelize.md, run under /usr/bin/time -v for the peak memory).
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "voxdag/voxelize.hpp"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s MODEL RESOLUTION [THREADS]\n", argv[0]);
    return 2;
  }
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  auto mesh = voxdag::load_mesh(argv[1]);
  if (!mesh) {
    std::fprintf(stderr, "%s\n", mesh.error().to_string().c_str());
    return 1;
  }
  const auto t1 = clock::now();
  voxdag::VoxelizeSettings s;
  s.resolution = static_cast<std::uint32_t>(std::strtoul(argv[2], nullptr, 10));
  if (argc > 3) s.threads = static_cast<std::uint32_t>(std::strtoul(argv[3], nullptr, 10));
  auto r = voxdag::voxelize(*mesh, s);
  if (!r) {
    std::fprintf(stderr, "%s\n", r.error().to_string().c_str());
    return 1;
  }
  const auto t2 = clock::now();
  const double load = std::chrono::duration<double>(t1 - t0).count();
  const double vox = std::chrono::duration<double>(t2 - t1).count();
  std::printf("triangles %zu images %zu warnings %zu\n", mesh->triangles.size(),
              mesh->images.size(), mesh->warnings.size());
  std::printf("resolution %u voxels %zu load %.2f s voxelize %.2f s\n", s.resolution, r->size(),
              load, vox);
  return 0;
}
