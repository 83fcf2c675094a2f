#pragma once
// A world is built into OUT.partial and renamed over OUT only when it is complete, so a failed
// or killed build never destroys a good world at OUT, even with --force. A stale .partial
// left by a killed build is ours to replace.

#include <filesystem>
#include <initializer_list>
#include <string>
#include <system_error>

#include "furrow/terrain_db/database.h"

namespace furrow::pre {

// An output path a command may write: not the file of any of its inputs (an export of a world
// over the world, an import over its raster), and, where something is there already, a regular
// file (not a folder or a device: a rename would replace /dev/full).
inline Status check_output(const std::filesystem::path& out, std::initializer_list<std::filesystem::path> inputs) {
  std::error_code ec;
  const auto st = std::filesystem::status(out, ec);
  if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    return make_error(ErrorCode::kInvalidArgument, out.string() + " is not a regular file");
  for (const auto& in : inputs)
    if (!in.empty() && std::filesystem::equivalent(out, in, ec))
      return make_error(ErrorCode::kInvalidArgument, out.string() + " is an input of this command: name another file to write");
  return Status::Ok();
}

class StagedOutput {
 public:
  explicit StagedOutput(std::filesystem::path out) : out_(std::move(out)), temp_(out_.string() + ".partial") {}
  StagedOutput(const StagedOutput&) = delete;
  StagedOutput& operator=(const StagedOutput&) = delete;
  ~StagedOutput() {
    if (!committed_) remove_with_sidecars(temp_);
  }

  const std::filesystem::path& temp() const { return temp_; }

  // Refuses an existing OUT unless overwrite; clears a stale OUT.partial.
  Status prepare(bool overwrite) const {
    std::error_code ec;
    if (std::filesystem::exists(out_, ec) && !overwrite)
      return make_error(ErrorCode::kInvalidArgument, out_.string() + " already exists (pass --force to replace it)");
    remove_with_sidecars(temp_);
    return Status::Ok();
  }

  // Closes the database (checkpointing its WAL into the file) and renames it over OUT.
  Status commit(tdb::TerrainDb&& db) {
    { tdb::TerrainDb closing = std::move(db); }
    std::error_code ec;
    for (const char* suffix : {"-wal", "-shm"}) std::filesystem::remove(out_.string() + suffix, ec);
    std::filesystem::rename(temp_, out_, ec);
    if (ec) return make_error(ErrorCode::kIo, "renaming " + temp_.string() + " to " + out_.string() + ": " + ec.message());
    remove_with_sidecars(temp_);
    committed_ = true;
    return Status::Ok();
  }

 private:
  static void remove_with_sidecars(const std::filesystem::path& p) {
    std::error_code ec;
    for (const char* suffix : {"", "-wal", "-shm", "-journal"}) std::filesystem::remove(p.string() + suffix, ec);
  }
  std::filesystem::path out_, temp_;
  bool committed_ = false;
};

}  // namespace furrow::pre
