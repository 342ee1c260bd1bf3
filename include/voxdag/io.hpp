// voxdag/io.hpp — whole-file reads and atomic writes.
//
// Every output voxdag produces goes through write_file_atomic(): the bytes go to a temporary file
// in the target's folder, which is synced and renamed over the target, so readers never see a
// half-written file and a failure leaves the previous file intact. Reentrant.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "voxdag/error.hpp"

namespace voxdag {

// Reads a whole file. kIo naming the file when it cannot be opened or read; kTooLarge when it is
// larger than `max_bytes`.
Result<std::vector<std::uint8_t>> read_file_bytes(const std::filesystem::path& path,
                                                  std::uint64_t max_bytes = 1ull << 40);

// A whole file's bytes, read-only: mapped (mmap, MAP_PRIVATE, PROT_READ) when the file is a
// regular file that can be mapped, else read into memory (pipes, FIFOs, /proc files, empty
// files, or when mmap fails). Owners of spans into bytes() keep the FileBytes alive (share it).
// Mapped, pages are read only when touched, and a reader pays memory only for those.
// Guarantee and its limit: the mapping shows the file as it was opened as long as nobody
// modifies the file in place; voxdag's writers never do (they rename a new file over the old
// one, which leaves the mapped inode intact). A file truncated in place by another program
// while mapped makes a later access past the new end raise SIGBUS; that is the one case where
// a mapped reader can crash, and `read` (mapped = false) avoids it. Thread-safe (const).
class FileBytes : public std::enable_shared_from_this<FileBytes> {
 public:
  // Opens `path`. map = false forces the read fallback. kIo naming the file when it cannot be
  // opened or read; kTooLarge when it is larger than max_bytes. Cost: mapped O(1) (no page
  // read), else one read of the file.
  static Result<std::shared_ptr<const FileBytes>> open(const std::filesystem::path& path,
                                                       bool map = true,
                                                       std::uint64_t max_bytes = 1ull << 40);
  ~FileBytes();
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;

  std::span<const std::uint8_t> bytes() const { return {data_, size_}; }
  bool mapped() const { return map_ != nullptr; }
  // Bytes [offset, offset + size) (within bytes(); checked by the caller) in memory of their own,
  // for data that will be read in full: mapped, a copy read with pread (in parallel 4 MiB pieces
  // in the current TBB arena) into a block on transparent huge pages (huge_pages.hpp), so that
  // reading them costs a few huge-page faults instead of one fault per 4 KiB to 64 KiB of the
  // mapping (on the development VM, faulting 26.5 MiB of a mapping costs more than copying it);
  // not mapped, a view of the bytes already read (no copy). `owner` keeps the memory alive (the
  // copy, or this FileBytes). Cost: O(size) copy; memory: size rounded up to 2 MiB.
  // kInvalidArgument when the range is not inside the file; kIo naming
  // the file and the offset when a read fails or the file is shorter than it was at open.
  struct Held {
    std::span<const std::uint8_t> bytes;
    std::shared_ptr<const void> owner;
  };
  Result<Held> hold(std::uint64_t offset, std::uint64_t size) const;

  // Hints that bytes [offset, offset + size) will not be needed soon: mapped, their whole pages
  // leave this process's resident memory (they are read again from the file if touched); read,
  // a no-op. No effect on the bytes' values.
  void release(std::uint64_t offset, std::uint64_t size) const;

 private:
  FileBytes() = default;
  void* map_ = nullptr;  // the mapping, or null
  int fd_ = -1;          // mapped: the file, kept open for hold()
  std::string name_;     // for messages
  std::vector<std::uint8_t> read_;
  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
};

// The extension of `path` in lower case, with its dot (".gltf"); "" when there is none.
std::string lower_extension(const std::filesystem::path& path);

// Writes `bytes` to `path` atomically (temporary "<path>.tmp.<pid>.<n>", fsync, rename).
// kIo naming the file on any failure, with the temporary removed. A symbolic link is followed
// (the link is kept, its target replaced atomically); an existing path that is not a regular
// file (/dev/null, a FIFO) is written in place, without a temporary; a directory is an error.
Result<void> write_file_atomic(const std::filesystem::path& path,
                               std::span<const std::uint8_t> bytes);

// Streams output through `produce`, which receives a sink to call with consecutive chunks; the file
// appears at `path` only when produce returns success. Same guarantees as write_file_atomic.
using ByteSink = std::function<Result<void>(std::span<const std::uint8_t>)>;
Result<void> write_file_atomic_stream(const std::filesystem::path& path,
                                      const std::function<Result<void>(const ByteSink&)>& produce);

// A byte sequence that is produced piecewise rather than held in one buffer (e.g. an encoded
// payload kept in temporary files): size() bytes, handed to a sink in bounded pieces, in order.
// read() may be called any number of times and gives the same bytes each time.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  virtual std::uint64_t size() const = 0;
  // Calls `sink` with consecutive pieces covering all size() bytes; stops at the first error
  // (the sink's, or kIo reading a temporary file).
  virtual Result<void> read(const ByteSink& sink) const = 0;
  // All size() bytes as one span when the source holds them in one piece in memory (valid as
  // long as the source lives), else nullopt (the default).
  virtual std::optional<std::span<const std::uint8_t>> contiguous() const { return std::nullopt; }
};

}  // namespace voxdag
