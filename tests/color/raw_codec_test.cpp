#include <gtest/gtest.h>
#include <rapidcheck/gtest.h>

#include "voxdag/color_stream.hpp"

namespace voxdag {
namespace {

RC_GTEST_PROP(RawCodec, RoundTrips, (const std::vector<std::uint8_t>& bytes)) {
  std::vector<Rgb8> colors;
  for (std::size_t i = 0; i + 2 < bytes.size(); i += 3)
    colors.push_back({bytes[i], bytes[i + 1], bytes[i + 2]});
  auto payload = encode_colors(colors, "raw");
  RC_ASSERT(payload.has_value());
  RC_ASSERT(payload->size() == 3 * colors.size());
  auto dec = raw_codec().open(*payload, colors.size());
  RC_ASSERT(dec.has_value());
  for (std::size_t i = 0; i < colors.size(); ++i) RC_ASSERT((*dec)->at(i) == colors[i]);
  std::vector<Rgb8> all(colors.size());
  (*dec)->decode(0, all);
  RC_ASSERT(all == colors);
}

TEST(RawCodec, RejectsWrongSizeAndOptions) {
  const std::vector<std::uint8_t> seven(7), three(3);
  auto dec = raw_codec().open(seven, 2);
  ASSERT_FALSE(dec);
  EXPECT_EQ(dec.error().code, ErrorCode::kCorrupt);
  auto huge = raw_codec().open(three, 1ull << 63);
  ASSERT_FALSE(huge);
  auto bad = encode_colors(std::vector<Rgb8>(2), "raw:fast");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  auto unknown = encode_colors(std::vector<Rgb8>(2), "nope");
  ASSERT_FALSE(unknown);
  EXPECT_NE(unknown.error().message.find("raw"), std::string::npos);
}

}  // namespace
}  // namespace voxdag
