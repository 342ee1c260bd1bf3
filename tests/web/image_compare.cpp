// voxdag_image_compare A.png B.png TOLERANCE MIN_FRACTION: the share of pixels whose every
// channel differs by at most TOLERANCE (0-255) between two images of the same size. Prints one
// JSON line; exit 0 when the share is at least MIN_FRACTION, 1 when below, 2 on bad input
// (missing file, different sizes). Used by tests/web/browser_test.sh (viewer vs voxdag render).
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>

#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: voxdag_image_compare A.png B.png TOLERANCE MIN_FRACTION\n");
    return 2;
  }
  int wa, ha, ca, wb, hb, cb;
  unsigned char* a = stbi_load(argv[1], &wa, &ha, &ca, 3);
  unsigned char* b = stbi_load(argv[2], &wb, &hb, &cb, 3);
  if (!a || !b) {
    std::fprintf(stderr, "voxdag_image_compare: cannot read %s\n", a ? argv[2] : argv[1]);
    return 2;
  }
  if (wa != wb || ha != hb) {
    std::fprintf(stderr, "voxdag_image_compare: sizes differ: %dx%d vs %dx%d\n", wa, ha, wb, hb);
    return 2;
  }
  const int tol = std::atoi(argv[3]);
  const double need = std::atof(argv[4]);
  const long n = static_cast<long>(wa) * ha;
  long within = 0, exact = 0;
  int max_diff = 0;
  for (long i = 0; i < n; ++i) {
    int d = 0;
    for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(int(a[3 * i + k]) - int(b[3 * i + k])));
    within += d <= tol;
    exact += d == 0;
    max_diff = std::max(max_diff, d);
  }
  const double share = n ? static_cast<double>(within) / n : 1.0;
  std::printf(
      "{\"a\": \"%s\", \"b\": \"%s\", \"width\": %d, \"height\": %d, \"tolerance\": %d, "
      "\"within\": %.5f, \"exact\": %.5f, \"max_diff\": %d, \"required\": %.4f}\n",
      argv[1], argv[2], wa, ha, tol, share, n ? double(exact) / n : 1.0, max_diff, need);
  stbi_image_free(a);
  stbi_image_free(b);
  return share >= need ? 0 : 1;
}
