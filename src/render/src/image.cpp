#include "furrow/render/image.h"

#include <png.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

namespace furrow::render {
namespace {

struct FileCloser { void operator()(std::FILE* f) const noexcept { if (f) std::fclose(f); } };
using File = std::unique_ptr<std::FILE, FileCloser>;

}  // namespace

Status write_png(const std::filesystem::path& path, const Image& image) {
  if (image.rgb.size() != std::size_t{image.width} * image.height * 3 || image.width == 0)
    return make_error(ErrorCode::kInvalidArgument, "image buffer does not match its size");
  File f(std::fopen(path.c_str(), "wb"));
  if (!f) return make_error(ErrorCode::kIo, path.string() + ": cannot open for writing");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    return make_error(ErrorCode::kIo, "libpng: out of memory");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return make_error(ErrorCode::kIo, path.string() + ": writing the PNG failed");
  }
  png_init_io(png, f.get());
  png_set_IHDR(png, info, image.width, image.height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 3);  // frames are large; level 3 is several times faster than 9
  png_write_info(png, info);
  for (std::uint32_t y = 0; y < image.height; ++y)
    png_write_row(png, const_cast<png_bytep>(&image.rgb[std::size_t{y} * image.width * 3]));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fflush(f.get()) != 0) return make_error(ErrorCode::kIo, path.string() + ": writing failed (disk full?)");
  return Status::Ok();
}

Result<Image> read_png(const std::filesystem::path& path) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str()))
    return make_error(ErrorCode::kInvalidArgument, path.string() + ": " + img.message);
  img.format = PNG_FORMAT_RGB;
  Image out;
  out.width = img.width;
  out.height = img.height;
  out.rgb.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, nullptr, out.rgb.data(), 0, nullptr)) {
    png_image_free(&img);
    return make_error(ErrorCode::kCorrupt, path.string() + ": " + img.message);
  }
  return out;
}

Result<ImageDiff> compare(const Image& a, const Image& b) {
  if (a.width != b.width || a.height != b.height || a.rgb.size() != b.rgb.size())
    return make_error(ErrorCode::kInvalidArgument, "images differ in size");
  ImageDiff d;
  double sum = 0;
  for (std::size_t k = 0; k < a.rgb.size(); ++k) {
    const double v = std::abs(static_cast<int>(a.rgb[k]) - static_cast<int>(b.rgb[k]));
    d.max = std::max(d.max, v);
    sum += v;
  }
  d.mean = a.rgb.empty() ? 0 : sum / static_cast<double>(a.rgb.size());
  return d;
}

AsyncPngWriter::AsyncPngWriter() : thread_([this] { loop(); }) {}
AsyncPngWriter::~AsyncPngWriter() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}
void AsyncPngWriter::write(std::filesystem::path path, Image image) {
  {
    std::lock_guard lock(mu_);
    queue_.emplace_back(std::move(path), std::move(image));
  }
  cv_.notify_all();
}
Status AsyncPngWriter::finish() {
  std::unique_lock lock(mu_);
  idle_.wait(lock, [&] { return queue_.empty() && !busy_; });
  return first_error_;
}
void AsyncPngWriter::loop() {
  for (;;) {
    std::pair<std::filesystem::path, Image> job;
    {
      std::unique_lock lock(mu_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;
      job = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
    }
    Status s = write_png(job.first, job.second);
    {
      std::lock_guard lock(mu_);
      busy_ = false;
      if (!s && first_error_) first_error_ = s;
    }
    idle_.notify_all();
  }
}

// --- the line plot ---------------------------------------------------------------------------
namespace {

// A 5 x 7 bitmap font for labels: digits, upper-case letters and a little punctuation.
const std::array<std::uint8_t, 7>* glyph(char c) {
  static const std::array<std::uint8_t, 7> kDigits[10] = {
      {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}, {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E},
      {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}, {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E},
      {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}, {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E},
      {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}, {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08},
      {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}, {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}};
  static const std::array<std::uint8_t, 7> kLetters[26] = {
      {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}, {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E},
      {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}, {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C},
      {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}, {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10},
      {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}, {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11},
      {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}, {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C},
      {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}, {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F},
      {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}, {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11},
      {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}, {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10},
      {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}, {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11},
      {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}, {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04},
      {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}, {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04},
      {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}, {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11},
      {0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0x04}, {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}};
  static const std::array<std::uint8_t, 7> kDot = {0, 0, 0, 0, 0, 0x0C, 0x0C}, kDash = {0, 0, 0, 0x1F, 0, 0, 0},
                                           kSlash = {0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10},
                                           kOpen = {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02},
                                           kClose = {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08},
                                           kColon = {0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0}, kPercent = {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03};
  if (c >= '0' && c <= '9') return &kDigits[c - '0'];
  if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  if (c >= 'A' && c <= 'Z') return &kLetters[c - 'A'];
  switch (c) {
    case '.': return &kDot;
    case '-': return &kDash;
    case '/': return &kSlash;
    case '(': return &kOpen;
    case ')': return &kClose;
    case ':': return &kColon;
    case '%': return &kPercent;
    default: return nullptr;
  }
}

struct Canvas {
  Image img;
  void set(int x, int y, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    if (x < 0 || y < 0 || x >= static_cast<int>(img.width) || y >= static_cast<int>(img.height)) return;
    std::uint8_t* p = &img.rgb[(static_cast<std::size_t>(y) * img.width + static_cast<std::size_t>(x)) * 3];
    p[0] = r; p[1] = g; p[2] = b;
  }
  void line(double x0, double y0, double x1, double y1, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    const int steps = static_cast<int>(std::max(std::fabs(x1 - x0), std::fabs(y1 - y0))) + 1;
    for (int s = 0; s <= steps; ++s) {
      const double t = static_cast<double>(s) / steps;
      const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))), y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
      set(x, y, r, g, b);
      set(x, y + 1, r, g, b);
    }
  }
  void text(int x, int y, const std::string& s, int scale = 2) {
    for (char c : s) {
      if (const auto* gl = glyph(c))
        for (int row = 0; row < 7; ++row)
          for (int col = 0; col < 5; ++col)
            if ((*gl)[static_cast<std::size_t>(row)] & (0x10 >> col))
              for (int dy = 0; dy < scale; ++dy)
                for (int dx = 0; dx < scale; ++dx) set(x + col * scale + dx, y + row * scale + dy, 30, 30, 30);
      x += 6 * scale;
    }
  }
};

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, std::fabs(v) >= 100 ? "%.0f" : std::fabs(v) >= 10 ? "%.1f" : "%.2f", v);
  return buf;
}

}  // namespace

Status write_line_plot(const std::filesystem::path& path, const std::string& title, const std::string& y_label,
                       const std::vector<PlotSeries>& series, std::uint32_t width, std::uint32_t height, const PlotAxes& axes) {
  Canvas c;
  c.img.width = width;
  c.img.height = height;
  c.img.rgb.assign(std::size_t{width} * height * 3, 255);
  const int left = 80, right = static_cast<int>(width) - 20, top = 40, bottom = static_cast<int>(height) - 50;
  std::size_t count = 1;
  double ymax = 0, ymin = 0;
  for (const auto& s : series) {
    count = std::max(count, s.y.size());
    for (double v : s.y)
      if (std::isfinite(v)) ymax = std::max(ymax, v), ymin = std::min(ymin, v);
  }
  ymax = ymax > 0 ? ymax * 1.1 : (ymin < 0 ? 0.0 : 1.0);
  ymin *= 1.1;
  const double span = ymax - ymin;
  auto py = [&](double v) { return bottom - (bottom - top) * (std::clamp(v, ymin, ymax) - ymin) / span; };
  for (int k = 0; k <= 5; ++k) {  // grid and ticks
    const double v = ymin + span * k / 5.0;
    const double y = py(v);
    for (int x = left; x <= right; x += 4) c.set(x, static_cast<int>(y), 210, 210, 210);
    c.text(8, static_cast<int>(y) - 7, number(v));
  }
  if (ymin < 0) c.line(left, static_cast<int>(py(0)), right, static_cast<int>(py(0)), 120, 120, 120);
  c.line(left, top, left, bottom, 0, 0, 0);
  c.line(left, bottom, right, bottom, 0, 0, 0);
  for (int k = 0; k <= 4; ++k) {
    const double x = left + (right - left) * k / 4.0;
    const double at = axes.x0 + axes.dx * static_cast<double>(count - 1) * k / 4.0;
    c.text(static_cast<int>(x) - 10, bottom + 10, axes.dx == 1 && axes.x0 == 0 ? std::to_string(static_cast<long long>(std::llround(at))) : number(at));
  }
  c.text(left, 10, title);
  c.text(right - 12 * static_cast<int>(y_label.size()), 10, y_label);
  c.text((left + right) / 2 - 30, bottom + 30, axes.x_label);
  int legend_y = top + 5;
  for (const auto& s : series) {
    for (std::size_t k = 1; k < s.y.size(); ++k) {
      const double x0 = left + (right - left) * static_cast<double>(k - 1) / static_cast<double>(std::max<std::size_t>(count - 1, 1));
      const double x1 = left + (right - left) * static_cast<double>(k) / static_cast<double>(std::max<std::size_t>(count - 1, 1));
      const double y0 = py(s.y[k - 1]);
      const double y1 = py(s.y[k]);
      c.line(x0, y0, x1, y1, s.r, s.g, s.b);
    }
    c.line(right - 220, legend_y + 7, right - 190, legend_y + 7, s.r, s.g, s.b);
    c.text(right - 180, legend_y, s.label);
    legend_y += 20;
  }
  return write_png(path, c.img);
}

}  // namespace furrow::render
