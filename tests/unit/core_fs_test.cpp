#include <catch2/catch.hpp>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>

#include "core/error.h"
#include "core/fs.h"

namespace fs = std::filesystem;

namespace {
fs::path temp_dir(const char* name) {
  auto d = fs::temp_directory_path() / (std::string("casrl_fs_test_") + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST_CASE("atomic write replaces the file and leaves no temporary behind", "[fs]") {
  const auto d = temp_dir("atomic");
  casrl::write_file_atomic(d / "a.txt", "first");
  casrl::write_file_atomic(d / "a.txt", "second");
  CHECK(casrl::read_file(d / "a.txt") == "second");
  int files = 0;
  for ([[maybe_unused]] auto& e : fs::directory_iterator(d)) ++files;
  CHECK(files == 1);
  fs::remove_all(d);
}

TEST_CASE("a failed atomic write keeps the previous file", "[fs]") {
  if (::geteuid() == 0) {
    // root ignores permission bits; use a path whose folder does not exist instead
    const auto d = temp_dir("fail_root");
    casrl::write_file_atomic(d / "keep.txt", "old");
    CHECK_THROWS_AS(casrl::write_file_atomic(d / "missing" / "keep.txt", "new"), casrl::OutputError);
    CHECK(casrl::read_file(d / "keep.txt") == "old");
    fs::remove_all(d);
    return;
  }
  const auto d = temp_dir("fail");
  casrl::write_file_atomic(d / "keep.txt", "old");
  ::chmod(d.c_str(), 0500);
  CHECK_THROWS_AS(casrl::write_file_atomic(d / "keep.txt", "new"), casrl::OutputError);
  ::chmod(d.c_str(), 0700);
  CHECK(casrl::read_file(d / "keep.txt") == "old");
  fs::remove_all(d);
}

TEST_CASE("reading a missing file names the path", "[fs]") {
  try {
    casrl::read_file("/nonexistent/casrl/file.csv");
    FAIL("expected an InputError");
  } catch (const casrl::InputError& e) {
    CHECK(std::string(e.what()).find("/nonexistent/casrl/file.csv") != std::string::npos);
  }
}

TEST_CASE("ensure_writable_dir rejects a path that is a file", "[fs]") {
  const auto d = temp_dir("notdir");
  casrl::write_file_atomic(d / "f", "x");
  CHECK_THROWS_AS(casrl::ensure_writable_dir(d / "f"), casrl::OutputError);
  fs::remove_all(d);
}
