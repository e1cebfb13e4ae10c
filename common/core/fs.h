#pragma once
// File helpers that never leave a half-written result behind.
#include <filesystem>
#include <string>
#include <string_view>

namespace casrl {

// Writes `data` to `path` atomically: temporary file in the same folder, fsync, rename.
// On failure throws OutputError and leaves any existing `path` untouched.
// Fault-injection hooks for tests (environment, read once): CASRL_TEST_SLOW_WRITE_MS=N writes in 16 KiB chunks N ms
// apart (a slow disk: a kill lands mid-write); CASRL_TEST_FAIL_WRITE=NAME fails writes to files named NAME (ENOSPC).
void write_file_atomic(const std::filesystem::path& path, std::string_view data);

// True when CASRL_TEST_FAIL_WRITE names this file (see above; other writers of outputs honour it too).
bool injected_write_failure(const std::filesystem::path& path);

// Creates `dir` (and parents) and checks that a file can be created in it; throws OutputError naming it.
void ensure_writable_dir(const std::filesystem::path& dir);

// Reads a whole file; throws InputError naming the path when it is missing or unreadable.
std::string read_file(const std::filesystem::path& path);

// Exclusive use of a run folder for as long as the object lives: two trainers (or learners) in one folder would
// interleave their checkpoints and logs, and one would delete the other's half-written checkpoint as a leftover.
// An flock(2) on DIR/.casrl-lock, which the kernel releases when the process ends in any way (SIGKILL too), so a
// crash never leaves a stale lock; the file holds the owner's pid for the message. Creates DIR (OutputError when it
// cannot); throws UsageError naming the folder and the owner's pid when another process holds it.
class RunFolderLock {
 public:
  static constexpr const char* kFileName = ".casrl-lock";
  explicit RunFolderLock(const std::filesystem::path& dir);
  ~RunFolderLock();
  RunFolderLock(const RunFolderLock&) = delete;
  RunFolderLock& operator=(const RunFolderLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace casrl
