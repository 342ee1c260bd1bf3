// bytes.hpp (private) — little-endian loads, stores and appends at unaligned addresses: the one
// home for the codecs' payload fields, the .vdag layout, the .vox and PLY readers and writers,
// and the glTF container. On a little-endian host each is one memcpy.
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <type_traits>
#include <vector>

namespace voxdag::bytes {

// The T (an integer or float of 1-8 bytes) stored little-endian at p.
template <class T>
inline T load_le(const std::uint8_t* p) {
  static_assert(std::is_trivially_copyable_v<T> && sizeof(T) <= 8);
  if constexpr (std::endian::native == std::endian::little) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return v;
  } else {
    using U = std::conditional_t<sizeof(T) <= 4, std::uint32_t, std::uint64_t>;
    U u = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) u |= U{p[i]} << (8 * i);
    T v;
    if constexpr (sizeof(T) == sizeof(U)) {
      std::memcpy(&v, &u, sizeof(T));
    } else {
      v = static_cast<T>(u);
    }
    return v;
  }
}

// Stores v little-endian at p (sizeof(T) bytes).
template <class T>
inline void store_le(std::uint8_t* p, T v) {
  static_assert(std::is_trivially_copyable_v<T> && sizeof(T) <= 8);
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(p, &v, sizeof(T));
  } else {
    using U = std::conditional_t<sizeof(T) <= 4, std::uint32_t, std::uint64_t>;
    U u = 0;
    if constexpr (sizeof(T) == sizeof(U)) {
      std::memcpy(&u, &v, sizeof(T));
    } else {
      u = static_cast<U>(static_cast<std::make_unsigned_t<T>>(v));
    }
    for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<std::uint8_t>(u >> (8 * i));
  }
}

// Appends v little-endian to out (may reallocate).
template <class T>
inline void append_le(std::vector<std::uint8_t>& out, T v) {
  const std::size_t at = out.size();
  out.resize(at + sizeof(T));
  store_le<T>(out.data() + at, v);
}

// Copies the elements of `src` (trivially copyable, in host byte order) to the bytes at dst,
// which must hold src.size_bytes(). Copies nothing for an empty span, whose data() may be null:
// memcpy from a null pointer is undefined even for 0 bytes (UBSan's nonnull check). No
// allocation.
template <class T>
inline void copy_bytes(void* dst, std::span<const T> src) {
  static_assert(std::is_trivially_copyable_v<T>);
  if (!src.empty()) std::memcpy(dst, src.data(), src.size_bytes());
}

}  // namespace voxdag::bytes
