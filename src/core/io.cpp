#include "voxdag/io.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include <fmt/format.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "core/huge_pages.hpp"

namespace voxdag {
namespace {

std::string errno_text() {
  return std::strerror(errno);
}

std::atomic<unsigned> g_tmp_counter{0};

}  // namespace

namespace {

// Reads an open file from its current position to its end and closes it. Errors as
// read_file_bytes.
Result<std::vector<std::uint8_t>> read_fd(int fd, const std::string& name,
                                          std::uint64_t max_bytes) {
  std::vector<std::uint8_t> out;
  const off_t end = ::lseek(fd, 0, SEEK_END);
  if (end > 0 && static_cast<std::uint64_t>(end) > max_bytes) {
    ::close(fd);
    return fail(ErrorCode::kTooLarge,
                fmt::format("file is {} bytes, more than the limit of {}", end, max_bytes), name);
  }
  if (end >= 0) {
    out.reserve(static_cast<std::size_t>(end));
    ::lseek(fd, 0, SEEK_SET);
  }
  std::uint8_t buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string msg = "read failed: " + errno_text();
      ::close(fd);
      return fail(ErrorCode::kIo, msg, name, static_cast<std::int64_t>(out.size()));
    }
    if (n == 0) break;
    out.insert(out.end(), buf, buf + n);
    if (out.size() > max_bytes) {
      ::close(fd);
      return fail(ErrorCode::kTooLarge,
                  fmt::format("file exceeds the limit of {} bytes", max_bytes), name);
    }
  }
  ::close(fd);
  return out;
}

}  // namespace

Result<std::vector<std::uint8_t>> read_file_bytes(const std::filesystem::path& path,
                                                  std::uint64_t max_bytes) {
  const std::string name = path.string();
  const int fd = ::open(name.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail(ErrorCode::kIo, "cannot open: " + errno_text(), name);
  return read_fd(fd, name, max_bytes);
}

Result<std::shared_ptr<const FileBytes>> FileBytes::open(const std::filesystem::path& path,
                                                         bool map, std::uint64_t max_bytes) {
  const std::string name = path.string();
  std::shared_ptr<FileBytes> out(new FileBytes());
  const int fd = ::open(name.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return fail(ErrorCode::kIo, "cannot open: " + errno_text(), name);
  struct stat st {};
  if (map && ::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    const auto size = static_cast<std::uint64_t>(st.st_size);
    if (size > max_bytes) {
      ::close(fd);
      return fail(ErrorCode::kTooLarge,
                  fmt::format("file is {} bytes, more than the limit of {}", size, max_bytes),
                  name);
    }
    void* m = ::mmap(nullptr, static_cast<std::size_t>(size), PROT_READ, MAP_PRIVATE, fd, 0);
    if (m != MAP_FAILED) {
      out->fd_ = fd;  // kept for hold()
      out->name_ = name;
      out->map_ = m;
      out->data_ = static_cast<const std::uint8_t*>(m);
      out->size_ = static_cast<std::size_t>(size);
      return std::shared_ptr<const FileBytes>(std::move(out));
    }
  }
  // Not mappable (a pipe, a FIFO, an empty file, a failed mmap): read this descriptor, so that
  // a FIFO's writer is not waited for twice.
  auto bytes = read_fd(fd, name, max_bytes);
  VOXDAG_RETURN_IF_ERROR(bytes);
  out->read_ = std::move(*bytes);
  out->data_ = out->read_.data();
  out->size_ = out->read_.size();
  return std::shared_ptr<const FileBytes>(std::move(out));
}

FileBytes::~FileBytes() {
  if (map_) ::munmap(map_, size_);
  if (fd_ >= 0) ::close(fd_);
}

Result<FileBytes::Held> FileBytes::hold(std::uint64_t offset, std::uint64_t size) const {
  if (offset > size_ || size > size_ - offset) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("hold: bytes [{}, +{}) outside the {}-byte file", offset, size, size_),
                name_, static_cast<std::int64_t>(offset));
  }
  if (!map_) return Held{bytes().subspan(offset, size), shared_from_this()};
  auto copy = std::make_shared<HugePageVector<std::uint8_t>>(static_cast<std::size_t>(size));
  std::uint8_t* dst = copy->data();
  constexpr std::uint64_t kPiece = 4 << 20;
  const std::uint64_t pieces = (size + kPiece - 1) / kPiece;
  std::atomic<std::int64_t> bad{-1};  // the file offset of a failed read, else -1
  std::atomic<int> bad_errno{0};
  tbb::parallel_for(tbb::blocked_range<std::uint64_t>(0, pieces, 1), [&](auto r) {
    for (std::uint64_t i = r.begin(); i < r.end(); ++i) {
      std::uint64_t at = i * kPiece;
      const std::uint64_t end = std::min(size, at + kPiece);
      while (at < end) {
        const ssize_t n = ::pread(fd_, dst + at, static_cast<std::size_t>(end - at),
                                  static_cast<off_t>(offset + at));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
          bad_errno.store(n < 0 ? errno : 0);
          bad.store(static_cast<std::int64_t>(offset + at));
          return;
        }
        at += static_cast<std::uint64_t>(n);
      }
    }
  });
  if (bad.load() >= 0) {
    const int e = bad_errno.load();
    return fail(ErrorCode::kIo,
                e ? "read failed: " + std::string(std::strerror(e))
                  : std::string("read failed: the file is shorter than when it was opened"),
                name_, bad.load());
  }
  const std::span<const std::uint8_t> bytes(dst, static_cast<std::size_t>(size));
  return Held{bytes, std::shared_ptr<const void>(std::move(copy))};
}

void FileBytes::release(std::uint64_t offset, std::uint64_t size) const {
  if (!map_ || offset >= size_) return;
  const auto page = static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
  const std::uint64_t end = std::min<std::uint64_t>(size_, offset + size);
  const std::uint64_t first = (offset + page - 1) / page * page;  // whole pages inside only
  const std::uint64_t last = end == size_ ? end : end / page * page;
  if (last <= first) return;
  ::madvise(static_cast<std::uint8_t*>(map_) + first, static_cast<std::size_t>(last - first),
            MADV_DONTNEED);
}

namespace {

// Writes everything `produce` gives to an open descriptor; `name` for messages.
Result<void> write_all(int fd, const std::string& name,
                       const std::function<Result<void>(const ByteSink&)>& produce) {
  std::uint64_t written = 0;
  const ByteSink sink = [&](std::span<const std::uint8_t> chunk) -> Result<void> {
    const std::uint8_t* p = chunk.data();
    std::size_t left = chunk.size();
    while (left > 0) {
      const ssize_t n = ::write(fd, p, left);
      if (n < 0) {
        if (errno == EINTR) continue;
        return fail(ErrorCode::kIo, "write failed: " + errno_text(), name,
                    static_cast<std::int64_t>(written));
      }
      p += n;
      left -= static_cast<std::size_t>(n);
      written += static_cast<std::uint64_t>(n);
    }
    return {};
  };
  if (auto r = produce(sink); !r) return tl::unexpected(with_file(r.error(), name));
  return {};
}

}  // namespace

Result<void> write_file_atomic_stream(const std::filesystem::path& path,
                                      const std::function<Result<void>(const ByteSink&)>& produce) {
  // A symlink is followed, so the link stays and its target gets the bytes; something that is
  // not a regular file (/dev/null, a FIFO) is written in place, never replaced by a rename.
  std::error_code ec;
  std::filesystem::path target = path;
  for (int hops = 0; std::filesystem::is_symlink(std::filesystem::symlink_status(target, ec));
       ++hops) {
    const std::filesystem::path next = std::filesystem::read_symlink(target, ec);
    if (ec || hops == 40) {
      return fail(ErrorCode::kIo,
                  ec ? "cannot read the symbolic link: " + ec.message() : "too many symbolic links",
                  path.string());
    }
    target = next.is_absolute() ? next : target.parent_path() / next;
  }
  const std::string name = target.string();
  const auto st = std::filesystem::status(target, ec);
  if (std::filesystem::is_directory(st)) {
    return fail(ErrorCode::kIo, "the output is a directory", name);
  }
  if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
    const int fd = ::open(name.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return fail(ErrorCode::kIo, "cannot open output: " + errno_text(), name);
    auto r = write_all(fd, name, produce);
    if (::close(fd) != 0 && r) return fail(ErrorCode::kIo, "close failed: " + errno_text(), name);
    return r;
  }

  const std::string tmp =
      fmt::format("{}.tmp.{}.{}", name, static_cast<long>(::getpid()), g_tmp_counter++);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return fail(ErrorCode::kIo, "cannot create output: " + errno_text(), name);
  auto cleanup = [&](Error e) -> Result<void> {
    ::close(fd);
    ::unlink(tmp.c_str());
    return tl::unexpected<Error>(std::move(e));
  };
  if (auto r = write_all(fd, name, produce); !r) return cleanup(r.error());
  if (::fsync(fd) != 0)
    return cleanup(Error{ErrorCode::kIo, "fsync failed: " + errno_text(), name});
  if (::close(fd) != 0) {
    ::unlink(tmp.c_str());
    return fail(ErrorCode::kIo, "close failed: " + errno_text(), name);
  }
  if (::rename(tmp.c_str(), name.c_str()) != 0) {
    const std::string msg = "cannot rename temporary into place: " + errno_text();
    ::unlink(tmp.c_str());
    return fail(ErrorCode::kIo, msg, name);
  }
  return {};
}

std::string lower_extension(const std::filesystem::path& path) {
  std::string e = path.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

Result<void> write_file_atomic(const std::filesystem::path& path,
                               std::span<const std::uint8_t> bytes) {
  return write_file_atomic_stream(path, [&](const ByteSink& sink) { return sink(bytes); });
}

}  // namespace voxdag
