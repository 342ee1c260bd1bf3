// owned_decoder.hpp — a decoder together with the payload bytes it borrows, for tests that open
// a payload they build on the fly (ColorCodec::open borrows the bytes; the caller keeps them).
#pragma once

#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "voxdag/color_stream.hpp"

namespace voxdag::test {

struct OwnedDecoder {
  std::vector<std::uint8_t> bytes;  // its heap buffer does not move with the struct
  std::unique_ptr<ColorDecoder> decoder;
  const ColorDecoder* operator->() const { return decoder.get(); }
  bool operator==(std::nullptr_t) const { return decoder == nullptr; }
  bool operator!=(std::nullptr_t) const { return decoder != nullptr; }
  explicit operator bool() const { return decoder != nullptr; }
};

// Opens a copy of `payload` with `codec`, expecting success (a gtest failure otherwise).
inline OwnedDecoder open_owned(const ColorCodec& codec, std::vector<std::uint8_t> payload,
                               std::uint64_t count) {
  OwnedDecoder out;
  out.bytes = std::move(payload);
  auto d = codec.open(out.bytes, count);
  EXPECT_TRUE(d) << d.error().to_string();
  if (d) out.decoder = std::move(*d);
  return out;
}

}  // namespace voxdag::test
