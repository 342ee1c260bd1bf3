// Opens a .vdag, looks a voxel up, re-encodes the colors with vbr, and checks that the image codec
// (another component, not linked here) is not registered: argv[1] the file, argv[2] "x y z" of an
// occupied voxel. Exit 0 when everything holds.
#include <cstdio>
#include <cstdlib>

#include <voxdag/color_stream.hpp>
#include <voxdag/scene.hpp>

int main(int argc, char** argv) {
  if (argc != 5) return 2;
  auto scene = voxdag::Scene::open(argv[1]);
  if (!scene) {
    std::printf("%s\n", scene.error().to_string().c_str());
    return 1;
  }
  const auto c = scene->color(std::atoi(argv[2]), std::atoi(argv[3]), std::atoi(argv[4]));
  if (!c) return std::printf("voxel is empty\n"), 1;
  const auto colors = scene->decoded_colors();
  auto vbr = voxdag::encode_colors(colors, "vbr:threshold=0");
  if (!vbr) return std::printf("%s\n", vbr.error().to_string().c_str()), 1;
  if (voxdag::find_codec("image")) return std::printf("image codec registered in core\n"), 1;
  std::printf("color %d %d %d, %zu colors, vbr %zu bytes\n", c->r, c->g, c->b, colors.size(),
              vbr->size());
  return 0;
}
