// voxdag/spill.hpp — unnamed temporary files for data that does not fit a memory budget.
//
// A SpillFile is created in a folder and unlinked at once (O_TMPFILE where the file system has
// it, else mkstemp + unlink), so it never shows in the folder and vanishes when the process ends
// however it ends: success, error, interrupt or kill. Used by mesh builds under `--memory` for
// the color stream and the encoded payload (docs/voxelize.md, "Memory budget and spilling").
//
// Thread safety: concurrent read_at() calls are safe; writes need external serialization.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>

#include "voxdag/error.hpp"

namespace voxdag {

class SpillFile {
 public:
  // Creates an unlinked temporary file in `dir`; an empty `dir` means $TMPDIR, else /tmp.
  // kIo naming the folder when it cannot be created (missing, not writable).
  static Result<std::unique_ptr<SpillFile>> create(const std::filesystem::path& dir);
  ~SpillFile();
  SpillFile(const SpillFile&) = delete;
  SpillFile& operator=(const SpillFile&) = delete;

  // Appends bytes at the end. kIo naming the folder on a failed or short write (a full disk,
  // RLIMIT_FSIZE); the file is then unusable.
  Result<void> append(std::span<const std::uint8_t> bytes);
  // Overwrites bytes inside the file (offset + size <= size()). kIo as append.
  Result<void> write_at(std::uint64_t offset, std::span<const std::uint8_t> bytes);
  // Reads bytes (offset + out.size() <= size()). kIo on a failed or short read.
  Result<void> read_at(std::uint64_t offset, std::span<std::uint8_t> out) const;
  // Bytes written so far.
  std::uint64_t size() const { return size_; }
  // The folder the file lives in, for messages.
  const std::string& where() const { return where_; }

  // The folder an empty `dir` stands for: $TMPDIR when set and not empty, else /tmp.
  static std::filesystem::path default_dir();

 private:
  SpillFile(int fd, std::string where) : fd_(fd), where_(std::move(where)) {}
  int fd_ = -1;
  std::string where_;
  std::uint64_t size_ = 0;
};

}  // namespace voxdag
