#pragma once
// A progress line for long jobs: done/total, rate, ETA, and a caller-supplied status text.
// On a terminal it redraws one line (stderr); otherwise it logs through spdlog at most every few seconds.
#include <chrono>
#include <cstdint>
#include <string>

namespace casrl {

class Progress {
 public:
  Progress(std::string label, std::int64_t total, std::string unit = "items");
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Advances by `n` and redraws if enough time passed.
  void tick(std::int64_t n = 1, const std::string& status = "");
  // Final line (always drawn).
  void finish(const std::string& status = "");

  double elapsed_s() const;

 private:
  void draw(bool final_line, const std::string& status);

  std::string label_;
  std::string unit_;
  std::int64_t total_;
  std::int64_t done_ = 0;
  bool tty_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

// "1h02m" / "3m05s" / "12.3s"
std::string format_duration(double seconds);

}  // namespace casrl
