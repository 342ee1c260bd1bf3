// SpillFile: unlinked temporary files (see voxdag/spill.hpp).
#include "voxdag/spill.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

#include <fmt/format.h>

namespace voxdag {

std::filesystem::path SpillFile::default_dir() {
  const char* t = std::getenv("TMPDIR");
  return t && *t ? std::filesystem::path(t) : std::filesystem::path("/tmp");
}

Result<std::unique_ptr<SpillFile>> SpillFile::create(const std::filesystem::path& dir_in) {
  const std::filesystem::path dir = dir_in.empty() ? default_dir() : dir_in;
  const std::string name = dir.string();
  int fd = -1;
  errno = EOPNOTSUPP;
#ifdef O_TMPFILE
  fd = ::open(name.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
#endif
  if (fd < 0 && errno != EACCES && errno != ENOENT && errno != ENOTDIR && errno != EROFS) {
    // The file system has no O_TMPFILE: a named file, unlinked at once.
    std::string tmpl = (dir / "voxdag-spill.XXXXXX").string();
    fd = ::mkostemp(tmpl.data(), O_CLOEXEC);
    if (fd >= 0) ::unlink(tmpl.c_str());
  }
  if (fd < 0) {
    return fail(ErrorCode::kIo,
                fmt::format("cannot create a temporary spill file in this folder: {} (choose "
                            "another with --spill-dir)",
                            std::strerror(errno)),
                name);
  }
  return std::unique_ptr<SpillFile>(new SpillFile(fd, name));
}

SpillFile::~SpillFile() {
  if (fd_ >= 0) ::close(fd_);
}

Result<void> SpillFile::write_at(std::uint64_t offset, std::span<const std::uint8_t> bytes) {
  const std::uint8_t* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::pwrite(fd_, p, left, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::strerror(errno) : "no space written";
      return fail(
          ErrorCode::kIo,
          fmt::format("writing the temporary spill file failed after {} bytes: {}", offset, why),
          where_);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
  if (offset > size_) size_ = offset;
  return {};
}

Result<void> SpillFile::append(std::span<const std::uint8_t> bytes) {
  return write_at(size_, bytes);
}

Result<void> SpillFile::read_at(std::uint64_t offset, std::span<std::uint8_t> out) const {
  std::uint8_t* p = out.data();
  std::size_t left = out.size();
  while (left > 0) {
    const ssize_t n = ::pread(fd_, p, left, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::strerror(errno) : "unexpected end of file";
      return fail(
          ErrorCode::kIo,
          fmt::format("reading the temporary spill file failed at byte {}: {}", offset, why),
          where_);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
  return {};
}

}  // namespace voxdag
