// Writes a 3x2 RGB PNG with voxdag::png to argv[1] and checks the file's signature and IHDR size.
// Exit 0 when both hold.
#include <cstdio>
#include <vector>

#include <voxdag/png.hpp>

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const std::vector<voxdag::Rgb8> px = {{255, 0, 0}, {0, 255, 0},     {0, 0, 255},
                                        {0, 0, 0},   {128, 128, 128}, {255, 255, 255}};
  if (auto w = voxdag::write_png_rgb(argv[1], px, 3, 2); !w) {
    return std::printf("%s\n", w.error().to_string().c_str()), 1;
  }
  std::FILE* f = std::fopen(argv[1], "rb");
  if (!f) return std::printf("no file\n"), 1;
  unsigned char b[24] = {};
  const bool read = std::fread(b, 1, sizeof b, f) == sizeof b;
  std::fclose(f);
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a};
  for (int i = 0; i < 8; ++i) {
    if (!read || b[i] != sig[i]) return std::printf("not a PNG\n"), 1;
  }
  if (b[19] != 3 || b[23] != 2) return std::printf("IHDR says %dx%d\n", b[19], b[23]), 1;
  std::printf("wrote a 3x2 PNG\n");
  return 0;
}
