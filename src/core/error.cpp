#include "voxdag/error.hpp"

#include <fmt/format.h>

namespace voxdag {

std::string_view error_code_name(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk:
      return "ok";
    case ErrorCode::kIo:
      return "io";
    case ErrorCode::kTruncated:
      return "truncated";
    case ErrorCode::kBadMagic:
      return "bad-magic";
    case ErrorCode::kUnsupported:
      return "unsupported";
    case ErrorCode::kCorrupt:
      return "corrupt";
    case ErrorCode::kChecksum:
      return "checksum";
    case ErrorCode::kTooLarge:
      return "too-large";
    case ErrorCode::kInvalidArgument:
      return "invalid-argument";
    case ErrorCode::kEmpty:
      return "empty";
    case ErrorCode::kInterrupted:
      return "interrupted";
  }
  return "unknown";
}

std::string Error::to_string() const {
  std::string out;
  if (!file.empty()) out += file + ": ";
  if (offset >= 0) out += fmt::format("at byte {}: ", offset);
  out += message;
  out += fmt::format(" [{}]", error_code_name(code));
  return out;
}

Error with_file(Error e, std::string_view file) {
  if (e.file.empty()) e.file = std::string(file);
  return e;
}

}  // namespace voxdag
