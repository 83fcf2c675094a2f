// A plain main() for a fuzz entry point, so that it is compiled and exercised with any compiler
// and without libFuzzer (CTest runs it):
//   <name>_regress                      the generated seeds (valid inputs, truncations, flips)
//   <name>_regress FILE|DIR...          each file, or every file under each directory (a crash
//                                       reproducer, a corpus)
//   <name>_regress --write-seeds DIR    writes the generated seeds, a seed corpus for libFuzzer

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <system_error>
#include <vector>

#include "fuzz_support.h"

namespace {

namespace fs = std::filesystem;

void run_one(const std::vector<std::uint8_t>& input) { LLVMFuzzerTestOneInput(input.data(), input.size()); }

bool run_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "cannot read %s\n", path.c_str());
    return false;
  }
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  run_one(bytes);
  return true;
}

int write_seeds(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    std::fprintf(stderr, "cannot create %s: %s\n", dir.c_str(), ec.message().c_str());
    return 1;
  }
  const auto inputs = furrow::fuzz::seeds();
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    const fs::path path = dir / ("seed-" + std::to_string(k));
    std::ofstream out(path, std::ios::binary);
    out.write(reinterpret_cast<const char*>(inputs[k].data()), static_cast<std::streamsize>(inputs[k].size()));
    if (!out) {
      std::fprintf(stderr, "cannot write %s\n", path.c_str());
      return 1;
    }
  }
  std::printf("wrote %zu seeds to %s\n", inputs.size(), dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args(argv + 1, argv + argc);
  if (!args.empty() && args[0] == "--write-seeds") {
    if (args.size() != 2) {
      std::fprintf(stderr, "usage: %s --write-seeds DIR\n", argv[0]);
      return 2;
    }
    return write_seeds(args[1]);
  }
  std::size_t runs = 0;
  if (args.empty()) {
    for (const auto& input : furrow::fuzz::seeds()) {
      run_one(input);
      ++runs;
    }
  }
  for (const auto& arg : args) {
    std::error_code ec;
    if (fs::is_directory(arg, ec)) {
      for (const auto& entry : fs::recursive_directory_iterator(arg, ec)) {
        if (!entry.is_regular_file()) continue;
        if (!run_file(entry.path())) return 1;
        ++runs;
      }
      if (ec) {
        std::fprintf(stderr, "cannot list %s: %s\n", arg.c_str(), ec.message().c_str());
        return 1;
      }
    } else {
      if (!run_file(arg)) return 1;
      ++runs;
    }
  }
  std::printf("%s: %zu inputs, no failures\n", argv[0], runs);
  return 0;
}
