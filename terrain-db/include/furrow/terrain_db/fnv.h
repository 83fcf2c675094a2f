#pragma once
// FNV-1a, 64-bit: a fingerprint to compare copies (tile hashes, world digests) and to spread
// keys (lock keys), not a defence against forgery.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace furrow::tdb {

struct Fnv1a64 {
  std::uint64_t h = 14695981039346656037ull;
  void add(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  }
  template <class T>
  void add_value(T v) { add(&v, sizeof v); }
  std::string hex() const {
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
    return buf;
  }
};

}  // namespace furrow::tdb
