#pragma once
// RGB images, PNG files (libpng), and a writer that encodes PNGs off the frame loop.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "furrow/terrain_db/result.h"

namespace furrow::render {

struct Image {
  std::uint32_t width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // row-major, top row first
};

Status write_png(const std::filesystem::path& path, const Image& image);
Result<Image> read_png(const std::filesystem::path& path);

// Max and mean absolute channel difference [0, 255]; images must be the same size.
struct ImageDiff { double max = 0, mean = 0; };
Result<ImageDiff> compare(const Image& a, const Image& b);

// Encodes and writes PNGs on its own thread (libpng takes ~100 ms for a 720p frame).
class AsyncPngWriter {
 public:
  AsyncPngWriter();
  ~AsyncPngWriter();  // writes what is queued, then stops
  AsyncPngWriter(const AsyncPngWriter&) = delete;
  AsyncPngWriter& operator=(const AsyncPngWriter&) = delete;
  void write(std::filesystem::path path, Image image);
  // Waits for everything queued; returns the first error, if any.
  Status finish();

 private:
  void loop();
  std::mutex mu_;
  std::condition_variable cv_, idle_;
  std::deque<std::pair<std::filesystem::path, Image>> queue_;
  bool stop_ = false, busy_ = false;
  Status first_error_;
  std::thread thread_;
};

// A line chart as a PNG: series of y values against their index, with axes, ticks and labels.
struct PlotSeries {
  std::string label;
  std::vector<double> y;
  std::uint8_t r = 0, g = 0, b = 0;
};
// The x axis: sample k lies at x0 + k dx (frames by default). The y axis spans 0 and every value.
struct PlotAxes {
  std::string x_label = "FRAME";
  double x0 = 0, dx = 1;
};
Status write_line_plot(const std::filesystem::path& path, const std::string& title, const std::string& y_label,
                       const std::vector<PlotSeries>& series, std::uint32_t width = 900, std::uint32_t height = 420,
                       const PlotAxes& axes = {});

}  // namespace furrow::render
