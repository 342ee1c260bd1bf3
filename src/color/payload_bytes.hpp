// payload_bytes.hpp (private) — unaligned little-endian loads and stores of codec payload
// fields, shared by the codecs under src/color/ (every supported target is little-endian).
#pragma once

#include <cstdint>
#include <cstring>

namespace voxdag::codec_bytes {

template <class T>
inline T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <class T>
inline void store(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace voxdag::codec_bytes
