#pragma once
// Result<T>: the error channel for bad data (corrupt blobs, truncated files, unknown versions).
// Programming mistakes are asserts; nothing here throws across a thread.

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace furrow {

enum class ErrorCode {
  kInvalidArgument,   // a caller-supplied value is out of range (absurd size, negative spacing)
  kNotFound,          // a file, a tile or a key that does not exist
  kCorrupt,           // bytes that fail a checksum, a bound or a consistency check
  kUnsupported,       // a format version or feature this build does not know
  kIo,                // the operating system or SQLite failed (disk full, permission)
  kBusy,              // another writer holds the database
};

const char* to_string(ErrorCode code) noexcept;

struct Error {
  ErrorCode code = ErrorCode::kInvalidArgument;
  std::string message;  // one line a user can act on
};

// A value or an Error. Access to the wrong alternative is an assert.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}          // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}      // NOLINT: implicit by design

  bool ok() const noexcept { return v_.index() == 0; }
  explicit operator bool() const noexcept { return ok(); }

  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const& { assert(!ok()); return std::get<1>(v_); }
  Error&& error() && { assert(!ok()); return std::get<1>(std::move(v_)); }

 private:
  std::variant<T, Error> v_;
};

// Status: a Result with no value.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT: implicit by design
  static Status Ok() { return {}; }

  bool ok() const noexcept { return ok_; }
  explicit operator bool() const noexcept { return ok_; }
  const Error& error() const& { assert(!ok_); return error_; }
  Error&& error() && { assert(!ok_); return std::move(error_); }

 private:
  Error error_;
  bool ok_ = true;
};

inline Error make_error(ErrorCode code, std::string message) { return Error{code, std::move(message)}; }

// A number as a message should show it: six significant digits, an exponent where needed ("1e-09",
// "1e+300", "nan"). std::to_string prints 1e-9 as "0.000000" and 1e300 as 301 digits.
std::string number(double v);

// A file a command reads: "P: no such file", "P: is a folder, not a file", "P: not a regular
// file" (a device, a pipe: unless streams, for inputs read once from the start such as a route
// from <(...)), kNotFound or kInvalidArgument; Ok for a regular file or a link to one.
Status check_input_file(const std::string& path, bool streams = false);

}  // namespace furrow

// Propagate an error from an expression that yields Status or Result<T>.
#define FURROW_TRY(expr)                                        \
  do {                                                          \
    auto furrow_try_status_ = (expr);                           \
    if (!furrow_try_status_) return std::move(furrow_try_status_).error(); \
  } while (0)
