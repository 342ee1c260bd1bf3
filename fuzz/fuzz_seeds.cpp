// Writes seed inputs for the codec targets (fuzz_codec.cpp's input layout) and the round-trip
// target into OUTDIR/<target>/: small coherent and noisy color streams encoded by each codec,
// and the same streams as encoder inputs. Usage: fuzz_seeds OUTDIR
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "voxdag/color_stream.hpp"

namespace {

void write(const std::filesystem::path& path, const std::vector<std::uint8_t>& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
}

void put_u32(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int i = 0; i < 4; ++i) v.push_back(static_cast<std::uint8_t>(x >> (8 * i)));
}

}  // namespace

int main(int argc, char** argv) {
  using namespace voxdag;
  if (argc != 2) {
    fmt::print(stderr, "usage: fuzz_seeds OUTDIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  std::mt19937 rng(1);
  std::vector<std::vector<Rgb8>> streams;
  for (std::size_t n : {0, 1, 15, 16, 17, 100, 1000, 20000}) {
    std::vector<Rgb8> smooth(n), noise(n);
    for (std::size_t i = 0; i < n; ++i) {
      smooth[i] = {static_cast<std::uint8_t>(i / 7), static_cast<std::uint8_t>(128 + (i % 13)),
                   static_cast<std::uint8_t>(200 - i / 50)};
      noise[i] = {static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
                  static_cast<std::uint8_t>(rng())};
    }
    streams.push_back(smooth);
    if (n <= 1000) streams.push_back(noise);
  }
  int files = 0;
  for (const ColorCodec* codec : all_codecs()) {
    const auto out = dir / fmt::format("fuzz_codec_{}", codec->name());
    std::filesystem::create_directories(out);
    std::vector<std::string> specs{std::string(codec->name())};
    if (codec->name() == "vbr")
      specs = {"vbr:threshold=0",
               "vbr",
               "vbr:threshold=0.2,endpoints=inset",
               "vbr:threshold=0,version=2",
               "vbr:version=2",
               "vbr:psnr=38.5",
               "vbr:threshold=0,version=3",
               "vbr:threshold=0.03,version=3"};
    if (codec->name() == "image") {
      specs = {"image:png",          "image:webp:effort=0",
               "image:webp:q=50",    "image:avif:q=60,effort=10",
               "image:jxl:effort=1", "image:jpeg:q=80"};
    }
    if (codec->name() == "block")
      specs = {"block",
               "block:step=0.05,block=64",
               "block:step=8,predict=1,block=256",
               "block:step=6,block=256,version=3",
               "block:psnr=38.5,block=64,version=3",
               "block:step=6,block=256,version=1",
               "block:psnr=38.5,block=64,version=4"};
    int k = 0;
    for (const auto& colors : streams) {
      for (const auto& spec : specs) {
        auto payload = encode_colors(colors, spec);
        if (!payload) continue;
        if (codec->name() == "block") {  // fuzz_block: the payload behind its checksums
          const auto bdir = dir / "fuzz_block";
          std::filesystem::create_directories(bdir);
          std::vector<std::uint8_t> seed{0};
          put_u32(seed, static_cast<std::uint32_t>(colors.size()));
          seed.push_back(0);
          seed.insert(seed.end(), payload->begin(), payload->end());
          write(bdir / fmt::format("payload_{}", k), seed);
          ++files;
        }
        std::vector<std::uint8_t> seed{0};
        put_u32(seed, static_cast<std::uint32_t>(colors.size()));
        put_u32(seed, static_cast<std::uint32_t>(colors.size() / 3));
        put_u32(seed, static_cast<std::uint32_t>(colors.size() / 2));
        seed.insert(seed.end(), payload->begin(), payload->end());
        write(out / fmt::format("decode_{}", k++), seed);
        ++files;
      }
      if (colors.size() <= 1000) {
        std::vector<std::uint8_t> seed{1, static_cast<std::uint8_t>(k)};
        for (const Rgb8 c : colors) seed.insert(seed.end(), {c.r, c.g, c.b});
        write(out / fmt::format("encode_{}", k++), seed);
        ++files;
      }
    }
  }
  const auto rt = dir / "fuzz_roundtrip";
  std::filesystem::create_directories(rt);
  for (int s = 0; s < 16; ++s) {
    std::vector<std::uint8_t> seed{static_cast<std::uint8_t>(s % 8),
                                   static_cast<std::uint8_t>(s * 5)};
    const int n = 1 + s * 20;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < 3; ++j) {  // a blob: coordinates near the middle
        const auto c = static_cast<std::uint16_t>(8 + i % 5 + j * (i % 3) + (rng() % 3));
        seed.push_back(static_cast<std::uint8_t>(c));
        seed.push_back(static_cast<std::uint8_t>(c >> 8));
      }
      seed.insert(seed.end(), {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(100),
                               static_cast<std::uint8_t>(200 - i)});
    }
    write(rt / fmt::format("seed_{}", s), seed);
    ++files;
  }
  fmt::print("fuzz_seeds: {} files under {}\n", files, dir.string());
  return 0;
}
