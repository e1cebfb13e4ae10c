#include "core/fs.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include "core/error.h"

namespace casrl {

namespace fs = std::filesystem;

namespace {

// Test hooks (fault injection; read once, unset in normal use):
//   CASRL_TEST_SLOW_WRITE_MS=N   write in 16 KiB chunks with N ms between them (a slow disk, so a SIGKILL lands
//                                mid-write)
//   CASRL_TEST_FAIL_WRITE=NAME   writes of files named NAME fail with ENOSPC (a full disk)
struct WriteHooks {
  int slow_ms = 0;
  std::string fail_name;
  WriteHooks() {
    if (const char* e = std::getenv("CASRL_TEST_SLOW_WRITE_MS")) slow_ms = std::atoi(e);
    if (const char* e = std::getenv("CASRL_TEST_FAIL_WRITE")) fail_name = e;
  }
};
const WriteHooks& hooks() {
  static const WriteHooks h;
  return h;
}

}  // namespace

bool injected_write_failure(const fs::path& path) {
  const WriteHooks& h = hooks();
  return !h.fail_name.empty() && path.filename() == h.fail_name;
}

void write_file_atomic(const fs::path& path, std::string_view data) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::string tmpl = (dir / ("." + path.filename().string() + ".tmpXXXXXX")).string();
  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) {
    throw OutputError("cannot write " + path.string() + ": " + std::strerror(errno));
  }
  // mkstemp creates 0600; results and checkpoints should get the usual permissions (0666 less the umask).
  const mode_t mask = ::umask(0);
  ::umask(mask);
  ::fchmod(fd, 0666 & ~mask);
  const char* p = data.data();
  std::size_t left = data.size();
  bool ok = true;
  const WriteHooks& h = hooks();
  while (left > 0) {
    if (injected_write_failure(path)) {
      errno = ENOSPC;
      ok = false;
      break;
    }
    const std::size_t chunk = h.slow_ms > 0 ? std::min<std::size_t>(left, 16384) : left;
    const ssize_t n = ::write(fd, p, chunk);
    if (n < 0) {
      if (errno == EINTR) continue;
      ok = false;
      break;
    }
    p += n;
    left -= static_cast<std::size_t>(n);
    if (h.slow_ms > 0 && left > 0) std::this_thread::sleep_for(std::chrono::milliseconds(h.slow_ms));
  }
  const int saved = errno;
  ok = ok && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok || std::rename(tmpl.c_str(), path.c_str()) != 0) {
    const int err = ok ? errno : saved;
    ::unlink(tmpl.c_str());
    throw OutputError("cannot write " + path.string() + ": " + std::strerror(err));
  }
  // Make the rename durable too.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void ensure_writable_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw OutputError("cannot create output folder " + dir.string() + ": " + ec.message());
  if (!fs::is_directory(dir)) throw OutputError("output path " + dir.string() + " is not a folder");
  if (::access(dir.c_str(), W_OK) != 0) {
    throw OutputError("output folder " + dir.string() + " is not writable: " + std::strerror(errno));
  }
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open " + path.string() + ": " + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw InputError("cannot read " + path.string());
  return ss.str();
}

RunFolderLock::RunFolderLock(const fs::path& dir) {
  ensure_writable_dir(dir);
  const fs::path file = dir / kFileName;
  fd_ = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw OutputError("cannot open " + file.string() + ": " + std::strerror(errno));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    std::string owner;
    char buf[32] = {};
    if (::pread(fd_, buf, sizeof buf - 1, 0) > 0) owner = std::string(buf).substr(0, std::string(buf).find('\n'));
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK) {
      throw UsageError("run folder " + dir.string() + " is in use by another casrl process" +
                       (owner.empty() ? "" : " (pid " + owner + ")") +
                       "; stop it first (it checkpoints on SIGINT) or use another --run-dir");
    }
    throw OutputError("cannot lock " + file.string() + ": " + std::strerror(err));
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  // The pid is only for the message above: if it cannot be written, the lock itself still holds.
  [[maybe_unused]] const bool wrote =
      ::ftruncate(fd_, 0) == 0 && ::pwrite(fd_, pid.data(), pid.size(), 0) == static_cast<ssize_t>(pid.size());
}

RunFolderLock::~RunFolderLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the flock
}

}  // namespace casrl
