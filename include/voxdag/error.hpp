// voxdag/error.hpp — errors as values at the API edge.
//
// Every fallible library call returns voxdag::Result<T> (tl::expected<T, voxdag::Error>). An Error
// carries a stable numbered code, a one-line human message, and where known the file and byte
// offset it concerns. Asserts are reserved for programmer errors; hostile input never asserts.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include <tl/expected.hpp>

namespace voxdag {

// Stable error codes: values never change meaning; new codes are appended.
enum class ErrorCode : std::uint32_t {
  kOk = 0,
  kIo = 1,               // the OS refused: open, read, write, rename failed
  kTruncated = 2,        // the file ends before a declared structure does
  kBadMagic = 3,         // not a file of the expected kind
  kUnsupported = 4,      // a valid file using a feature or version we do not read
  kCorrupt = 5,          // a field is out of range or inconsistent with another
  kChecksum = 6,         // a section checksum does not match
  kTooLarge = 7,         // a declared size exceeds what the file or a limit allows
  kInvalidArgument = 8,  // a caller-provided setting is out of range
  kEmpty = 9,            // the input holds nothing to build from
  kInterrupted = 10,     // the user interrupted the operation
};

// Short stable name of a code, e.g. "truncated". Never allocates.
std::string_view error_code_name(ErrorCode code);

// A failure: code, message, and optionally the file and byte offset it concerns.
struct Error {
  ErrorCode code = ErrorCode::kOk;
  std::string message;       // one line, lower case start, no trailing period
  std::string file;          // empty when not about a file
  std::int64_t offset = -1;  // byte offset in `file`, or -1 when not meaningful

  // "FILE: at byte OFFSET: MESSAGE [code]" with the parts that are known.
  std::string to_string() const;
};

template <class T>
using Result = tl::expected<T, Error>;

// Builds an unexpected Error: `return fail(ErrorCode::kCorrupt, "bad size", file, offset);`
inline tl::unexpected<Error> fail(ErrorCode code, std::string message, std::string file = {},
                                  std::int64_t offset = -1) {
  return tl::unexpected<Error>(Error{code, std::move(message), std::move(file), offset});
}

// Returns `e` with `file` filled in when it was empty (used when a buffer parser's error is
// reported for a named file).
Error with_file(Error e, std::string_view file);

}  // namespace voxdag
