#pragma once
// A progress bar on a terminal, silence in a pipe. Draws on stderr, at most ten times a second.

#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace furrow::cli {

class Progress {
 public:
  explicit Progress(std::string label, bool enabled = true) : label_(std::move(label)), tty_(enabled && isatty(STDERR_FILENO)) {}
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  ~Progress() { finish(); }

  void update(std::uint64_t done, std::uint64_t total) {
    if (!tty_ || total == 0) return;
    const auto now = std::chrono::steady_clock::now();
    if (done < total && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    const double f = static_cast<double>(done) / static_cast<double>(total);
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const int width = 30;
    const int filled = static_cast<int>(f * width);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(width, '.');
    const double eta = f > 0.001 ? elapsed * (1 - f) / f : 0;
    std::fprintf(stderr, "\r%s [%s] %5.1f%% %llu/%llu  %.0fs, ETA %.0fs ", label_.c_str(), bar.c_str(), 100 * f,
                 static_cast<unsigned long long>(done), static_cast<unsigned long long>(total), elapsed, eta);
    std::fflush(stderr);
    drawn_ = true;
  }
  void finish() {
    if (drawn_) std::fputc('\n', stderr);
    drawn_ = false;
  }

 private:
  std::string label_;
  bool tty_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace furrow::cli
