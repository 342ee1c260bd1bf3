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

// Error propagation inside functions that return a voxdag::Result<U> (any U):
//   VOXDAG_RETURN_IF_ERROR(write_all(out));      // a call returning a Result<T>, or
//   auto mesh = load_mesh(path);                 // a Result<T> already named
//   VOXDAG_RETURN_IF_ERROR(mesh);                // ... then *mesh, mesh->
// return the error unchanged when the Result holds one (the expression is evaluated once).
//   VOXDAG_ASSIGN_OR_RETURN(auto mesh, load_mesh(path));   // mesh is the value itself
// does the same and declares (or assigns) the value. Errors that need a file name or an offset
// added are still written out: `if (!r) return tl::unexpected(with_file(r.error(), name));`.
#define VOXDAG_RETURN_IF_ERROR(result)                                    \
  do {                                                                    \
    const auto& voxdag_result_ = (result);                                \
    if (!voxdag_result_) return ::tl::unexpected(voxdag_result_.error()); \
  } while (false)

#define VOXDAG_CONCAT_INNER_(a, b) a##b
#define VOXDAG_CONCAT_(a, b) VOXDAG_CONCAT_INNER_(a, b)
#define VOXDAG_ASSIGN_OR_RETURN(lhs, expr) \
  VOXDAG_ASSIGN_OR_RETURN_(VOXDAG_CONCAT_(voxdag_result_, __LINE__), lhs, expr)
#define VOXDAG_ASSIGN_OR_RETURN_(tmp, lhs, expr)             \
  auto tmp = (expr);                                         \
  if (!tmp) return ::tl::unexpected(std::move(tmp).error()); \
  lhs = std::move(*tmp)
