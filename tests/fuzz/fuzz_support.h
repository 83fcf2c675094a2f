#pragma once
// Shared by the fuzz targets and their regression runner (regress_main.cpp).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/envelope.h"

// The libFuzzer entry point; each fuzz_<name>.cpp defines it. It returns 0 and aborts when a
// property fails (sanitizers report memory errors and undefined behaviour on their own).
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace furrow::fuzz {

// Inputs generated from the public API: valid ones, every kind of truncation, bit flips. The
// regression runner feeds them to the entry point; `--write-seeds DIR` writes them out as a
// libFuzzer seed corpus, so that no binary file needs committing.
std::vector<std::vector<std::uint8_t>> seeds();

// Aborts with a message when a property of the code under test fails.
[[noreturn]] inline void property_failed(const char* target, const char* what) {
  std::fprintf(stderr, "%s: property failed: %s\n", target, what);
  std::abort();
}

// A golden blob from tests/data/layers (a format version the encoders no longer write, as a
// seed); empty when the file is missing.
inline std::vector<std::uint8_t> golden_blob(const char* name) {
  std::vector<std::uint8_t> out;
  const std::string path = std::string(FURROW_TEST_DATA_DIR) + "/layers/" + name;
  if (std::FILE* f = std::fopen(path.c_str(), "rb")) {
    std::uint8_t buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) out.insert(out.end(), buf, buf + n);
    std::fclose(f);
  }
  return out;
}

// A target's property check: aborts naming the target when a property fails.
struct Require {
  const char* target;
  void operator()(bool ok, const char* what) const {
    if (!ok) property_failed(target, what);
  }
};

// Runs `check` on the input and, when it is an envelope, on a copy with its stored size and
// header CRC made consistent (tdb::reseal_envelope): mutations then reach the layer header and
// the payload instead of stopping at the checksum.
template <typename Check>
void run_with_resealed_envelope(std::span<const std::uint8_t> input, Check check) {
  check(input);
  if (input.size() >= 24 && input[0] == 'F' && input[1] == 'R' && input[2] == 'L' && input[3] == 'B') {
    std::vector<std::uint8_t> fixed(input.begin(), input.end());
    furrow::tdb::reseal_envelope(fixed);
    check(std::span<const std::uint8_t>(fixed));
  }
}

// Every truncated prefix of `base`, one byte too long, and each byte flipped three ways.
inline void add_damaged(std::vector<std::vector<std::uint8_t>>& out, std::vector<std::uint8_t> base) {
  for (std::size_t len = 0; len < base.size(); ++len) out.emplace_back(base.begin(), base.begin() + static_cast<std::ptrdiff_t>(len));
  auto longer = base;
  longer.push_back(0);
  out.push_back(longer);
  for (std::size_t k = 0; k < base.size(); ++k)
    for (const std::uint8_t mask : {std::uint8_t{0x01}, std::uint8_t{0x80}, std::uint8_t{0xff}}) {
      auto flipped = base;
      flipped[k] ^= mask;
      out.push_back(std::move(flipped));
    }
}

}  // namespace furrow::fuzz
