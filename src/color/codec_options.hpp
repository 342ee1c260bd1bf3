// The "key=value,key=value" option lists of codec specs (docs/codecs.md), split once for every
// codec that takes options. Internal to src/color/.
#pragma once

#include <string_view>
#include <vector>

namespace voxdag::detail {

// One item of an option list: the text before the first '=', the text after it, and whether
// there was an '=' at all (so each codec can word its own "needs a value" error).
struct CodecOption {
  std::string_view key, value;
  bool has_value = false;
};

// Splits `options` at each ',' into items, in order; "" gives none. The views point into
// `options`. O(length), allocates the vector. Never fails: the codecs judge keys and values.
inline std::vector<CodecOption> split_codec_options(std::string_view options) {
  std::vector<CodecOption> items;
  bool more = !options.empty();
  while (more) {
    const std::size_t comma = options.find(',');
    const std::string_view item = options.substr(0, comma);
    more = comma != std::string_view::npos;
    options = more ? options.substr(comma + 1) : std::string_view{};
    const std::size_t eq = item.find('=');
    items.push_back({item.substr(0, eq),
                     eq == std::string_view::npos ? std::string_view{} : item.substr(eq + 1),
                     eq != std::string_view::npos});
  }
  return items;
}

}  // namespace voxdag::detail
