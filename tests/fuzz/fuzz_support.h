#pragma once
// Shared by the fuzz targets and their regression runner (regress_main.cpp).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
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

}  // namespace furrow::fuzz
