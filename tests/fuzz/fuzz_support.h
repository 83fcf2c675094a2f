#pragma once
// Shared by the fuzz targets and their regression runner (regress_main.cpp).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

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

}  // namespace furrow::fuzz
