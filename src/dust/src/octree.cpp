#include "furrow/dust/octree.h"

#include <algorithm>
#include <bitset>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <octomap/OcTree.h>
#include <sstream>
#include <system_error>

#include "furrow/dust/emission.h"

namespace furrow::dust {
namespace {

constexpr const char* kOtHeader = "# Octomap OcTree file";
constexpr const char* kBtHeader = "# Octomap OcTree binary file";
constexpr const char* kFrameTag = "# furrow-dust v1 origin";
constexpr unsigned kTreeDepth = 16;
// Log-odds bounds a voxel is held within: occupancy 1e-4 .. 0.9999.
constexpr float kMinLogOdds = -9.21f, kMaxLogOdds = 9.21f;

Error corrupt_file(const std::filesystem::path& p, const std::string& m) {
  return make_error(ErrorCode::kCorrupt, p.string() + ": " + m);
}
Error foreign(const std::filesystem::path& p, const std::string& m) {
  return make_error(ErrorCode::kUnsupported, p.string() + ": " + m);
}

std::string frame_line(const SnapshotFrame& f) {
  std::ostringstream s;
  s << std::setprecision(17) << kFrameTag << ' ' << f.origin_x << ' ' << f.origin_y << ' ' << f.origin_z << " time " << f.time_s << " block " << f.block_m;
  return s.str();
}

Status write_file(const std::filesystem::path& path, const std::string& bytes) {
  const std::filesystem::path partial = path.string() + ".partial";
  {
    std::ofstream out(partial, std::ios::binary | std::ios::trunc);
    if (!out) return make_error(ErrorCode::kIo, "cannot write " + partial.string());
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(partial, ec);
      return make_error(ErrorCode::kIo, "cannot write " + partial.string());
    }
  }
  std::error_code ec;
  std::filesystem::rename(partial, path, ec);
  if (ec) return make_error(ErrorCode::kIo, "cannot rename " + partial.string() + ": " + ec.message());
  return {};
}

std::string header(const char* first, const std::string& id, std::size_t size, double res, const SnapshotFrame& f) {
  std::ostringstream s;
  s << first << "\n# written by furrow (octovis and OctoMap's tools read it)\n" << frame_line(f) << "\n";
  s << "id " << id << "\nsize " << size << "\n" << std::setprecision(17) << "res " << res << "\ndata\n";
  return s.str();
}

// A file's header, parsed and checked; `data` is where the node data starts.
struct Header {
  std::string id;
  std::uint64_t size = 0;
  double res = 0;
  std::optional<SnapshotFrame> frame;
  std::size_t data = 0;
};

Result<Header> parse_header(const std::filesystem::path& path, const std::string& bytes, const char* first) {
  Header h;
  std::size_t pos = 0;
  auto next_line = [&](std::string& line) {
    const std::size_t end = bytes.find('\n', pos);
    if (end == std::string::npos || end - pos > 4096) return false;
    line.assign(bytes, pos, end - pos);
    pos = end + 1;
    return true;
  };
  std::string line;
  if (!next_line(line) || line != first) {
    if (line == (std::strcmp(first, kOtHeader) == 0 ? kBtHeader : kOtHeader))
      return foreign(path, std::strcmp(first, kOtHeader) == 0 ? "is a binary occupancy tree (.bt): concentrations are in the .ot"
                                                              : "is a general octree file (.ot), not a binary one");
    return foreign(path, "not an OctoMap file");
  }
  bool have_res = false, have_size = false;
  for (int lines = 0;; ++lines) {
    if (lines > 64 || !next_line(line)) return corrupt_file(path, "header ends before its data");
    if (line == "data") break;
    if (line.rfind(kFrameTag, 0) == 0) {
      std::istringstream in(line.substr(std::strlen(kFrameTag)));
      SnapshotFrame f;
      std::string time_word, block_word;
      if (!(in >> f.origin_x >> f.origin_y >> f.origin_z >> time_word >> f.time_s >> block_word >> f.block_m) || time_word != "time" ||
          block_word != "block" || !std::isfinite(f.origin_x) || !std::isfinite(f.origin_y) || !std::isfinite(f.origin_z) ||
          !std::isfinite(f.time_s) || !(f.block_m > 0 && f.block_m < 1e6))
        return corrupt_file(path, "damaged furrow-dust header line");
      h.frame = f;
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    std::string key;
    in >> key;
    if (key == "id") {
      in >> h.id;
    } else if (key == "size") {
      if (!(in >> h.size)) return corrupt_file(path, "damaged size in the header");
      have_size = true;
    } else if (key == "res") {
      if (!(in >> h.res) || !(h.res >= 1e-3 && h.res <= 100)) return corrupt_file(path, "resolution out of range (1 mm .. 100 m)");
      have_res = true;
    } else {
      return corrupt_file(path, "unknown header line '" + line.substr(0, 40) + "'");
    }
  }
  if (!have_res || !have_size || h.id.empty()) return corrupt_file(path, "header lacks id, size or res");
  h.data = pos;
  return h;
}

// Walks the node data of a .ot (3 floats and a child mask a node) or a .bt (two bytes of 2-bit
// child codes a node), checking depth, values and that it ends exactly at the end of the file.
Result<std::uint64_t> check_ot_nodes(const std::filesystem::path& path, std::string_view data) {
  std::size_t pos = 0;
  std::uint64_t nodes = 0;
  constexpr std::size_t kNodeBytes = 3 * sizeof(float);
  // Iterative walk: (depth) of each node still to read, children pushed in reverse.
  std::vector<unsigned> todo;
  if (!data.empty()) todo.push_back(0);
  while (!todo.empty()) {
    const unsigned depth = todo.back();
    todo.pop_back();
    if (data.size() - pos < kNodeBytes + 1) return corrupt_file(path, "truncated node data");
    float v[3];
    std::memcpy(v, data.data() + pos, kNodeBytes);
    pos += kNodeBytes;
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]) || v[1] < 0 || v[2] < 0)
      return corrupt_file(path, "a node holds a value that is not finite or a negative concentration");
    const auto mask = static_cast<unsigned char>(data[pos++]);
    ++nodes;
    if (mask != 0 && depth >= kTreeDepth) return corrupt_file(path, "nodes deeper than OctoMap's 16 levels");
    for (int i = 7; i >= 0; --i)
      if (mask & (1u << i)) todo.push_back(depth + 1);
  }
  if (pos != data.size()) return corrupt_file(path, "bytes after the tree's last node");
  return nodes;
}

Result<std::uint64_t> check_bt_nodes(const std::filesystem::path& path, std::string_view data) {
  std::size_t pos = 0;
  std::uint64_t nodes = 0;
  std::vector<unsigned> todo;
  if (!data.empty()) todo.push_back(0), nodes = 1;
  while (!todo.empty()) {
    const unsigned depth = todo.back();
    todo.pop_back();
    if (data.size() - pos < 2) return corrupt_file(path, "truncated node data");
    const std::uint16_t codes = static_cast<std::uint16_t>(static_cast<unsigned char>(data[pos]) | (static_cast<unsigned char>(data[pos + 1]) << 8));
    pos += 2;
    for (int i = 7; i >= 0; --i) {
      const unsigned code = (codes >> (2 * i)) & 3u;
      if (code == 0) continue;
      ++nodes;
      if (code == 3) {
        if (depth + 1 >= kTreeDepth) return corrupt_file(path, "nodes deeper than OctoMap's 16 levels");
        todo.push_back(depth + 1);
      }
    }
  }
  if (pos != data.size()) return corrupt_file(path, "bytes after the tree's last node");
  return nodes;
}

Result<std::string> slurp(const std::filesystem::path& path) {
  std::error_code ec;
  FURROW_TRY(check_input_file(path.string()));
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return make_error(ErrorCode::kIo, path.string() + ": " + ec.message());
  if (size > (4ull << 30)) return corrupt_file(path, "larger than any dust snapshot (4 GiB)");
  std::ifstream in(path, std::ios::binary);
  std::string bytes(size, '\0');
  if (!in.read(bytes.data(), static_cast<std::streamsize>(size))) return make_error(ErrorCode::kIo, path.string() + ": cannot read");
  return bytes;
}

}  // namespace

std::istream& DustNode::readData(std::istream& s) {
  s.read(reinterpret_cast<char*>(&value), sizeof(value));
  s.read(reinterpret_cast<char*>(&concentration_), sizeof(concentration_));
  s.read(reinterpret_cast<char*>(&extinction_), sizeof(extinction_));
  return s;
}

std::ostream& DustNode::writeData(std::ostream& s) const {
  s.write(reinterpret_cast<const char*>(&value), sizeof(value));
  s.write(reinterpret_cast<const char*>(&concentration_), sizeof(concentration_));
  s.write(reinterpret_cast<const char*>(&extinction_), sizeof(extinction_));
  return s;
}

DustOcTree::DustOcTree(double resolution_m) : OccupancyOcTreeBase<DustNode>(resolution_m) {
  setClampingThresMin(octomap::probability(kMinLogOdds));
  setClampingThresMax(octomap::probability(kMaxLogOdds));
  set_occupied_visibility_m(occupied_visibility_m_);
}

bool DustOcTree::isNodeCollapsible(const DustNode* node) const {
  if (!nodeChildExists(node, 0)) return false;
  const DustNode* first = getNodeChild(node, 0);
  if (nodeHasChildren(first)) return false;
  for (unsigned i = 1; i < 8; ++i)
    if (!nodeChildExists(node, i) || nodeHasChildren(getNodeChild(node, i)) || !(*getNodeChild(node, i) == *first)) return false;
  return true;
}

float DustOcTree::log_odds_for(float extinction_per_m) const {
  // p = 1 - exp(-sigma res): logit(p) = log((1 - e) / e) with e = exp(-sigma res).
  const double x = std::max(1e-9, static_cast<double>(extinction_per_m) * resolution);
  const double logit = std::log(-std::expm1(-x)) + x;
  return static_cast<float>(std::clamp(logit, static_cast<double>(kMinLogOdds), static_cast<double>(kMaxLogOdds)));
}

void DustOcTree::set_occupied_visibility_m(double v) {
  occupied_visibility_m_ = v;
  // Koschmieder: visibility 3.912 / sigma; occupied where sigma reaches that of v.
  setOccupancyThres(octomap::probability(log_odds_for(static_cast<float>(3.912 / v))));
}

DustNode* DustOcTree::set_voxel(const octomap::OcTreeKey& key, float concentration_mg_m3, float extinction_per_m) {
  DustNode* n = setNodeValue(key, log_odds_for(extinction_per_m), /*lazy_eval=*/true);
  if (n) n->set_dust(concentration_mg_m3, extinction_per_m);
  return n;
}

void DustOcTree::update_inner() {
  if (root) update_inner_recurs(root, 0);
}

void DustOcTree::update_inner_recurs(DustNode* node, unsigned depth) {
  if (!nodeHasChildren(node)) return;
  float lo = -std::numeric_limits<float>::infinity(), c = 0, e = 0;
  for (unsigned i = 0; i < 8; ++i)
    if (nodeChildExists(node, i)) {
      DustNode* child = getNodeChild(node, i);
      if (depth + 1 < tree_depth) update_inner_recurs(child, depth + 1);
      lo = std::max(lo, child->getLogOdds());
      c = std::max(c, child->concentration_);
      e = std::max(e, child->extinction_);
    }
  node->setLogOdds(lo);
  node->set_dust(c, e);
}

Status write_ot(const std::filesystem::path& path, const DustOcTree& tree, const SnapshotFrame& frame) {
  std::ostringstream s;
  s << header(kOtHeader, tree.getTreeType(), tree.size(), tree.getResolution(), frame);
  tree.writeData(s);
  return write_file(path, s.str());
}

Status write_bt(const std::filesystem::path& path, const DustOcTree& tree, const SnapshotFrame& frame) {
  // OctoMap's OcTree of the same voxels and occupancy threshold; its binary writer keeps one
  // bit of occupancy a voxel (and prunes equal neighbours), which is what viewers show.
  octomap::OcTree occ(tree.getResolution());
  occ.setOccupancyThres(tree.getOccupancyThres());
  occ.setClampingThresMin(tree.getClampingThresMin());
  occ.setClampingThresMax(tree.getClampingThresMax());
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) occ.setNodeValue(it.getKey(), it->getLogOdds(), true);
  occ.updateInnerOccupancy();
  occ.toMaxLikelihood();
  occ.prune();
  std::ostringstream s;
  s << header(kBtHeader, occ.getTreeType(), occ.size(), occ.getResolution(), frame);
  occ.writeBinaryData(s);
  return write_file(path, s.str());
}

Result<Snapshot> read_ot(const std::filesystem::path& path) {
  auto bytes = slurp(path);
  if (!bytes) return bytes.error();
  auto h = parse_header(path, *bytes, kOtHeader);
  if (!h) return h.error();
  if (h->id != "DustOcTree") return foreign(path, "holds an OctoMap " + h->id.substr(0, 40) + ", not furrow's DustOcTree");
  if (!h->frame) return foreign(path, "has no furrow-dust header line (its origin is unknown)");
  const std::string_view data = std::string_view(*bytes).substr(h->data);
  auto nodes = check_ot_nodes(path, data);
  if (!nodes) return nodes.error();
  if (*nodes != h->size) return corrupt_file(path, "holds " + std::to_string(*nodes) + " nodes, its header says " + std::to_string(h->size));
  Snapshot snap;
  snap.frame = *h->frame;
  snap.tree = std::make_unique<DustOcTree>(h->res);
  if (!data.empty()) {
    std::istringstream in(std::string(data), std::ios::binary);
    snap.tree->readData(in);
    if (!in) return corrupt_file(path, "OctoMap could not read the node data");
  }
  return snap;
}

Result<SnapshotFrame> check_bt(const std::filesystem::path& path) {
  auto bytes = slurp(path);
  if (!bytes) return bytes.error();
  auto h = parse_header(path, *bytes, kBtHeader);
  if (!h) return h.error();
  if (!h->frame) return foreign(path, "has no furrow-dust header line (its origin is unknown)");
  auto nodes = check_bt_nodes(path, std::string_view(*bytes).substr(h->data));
  if (!nodes) return nodes.error();
  if (*nodes != h->size) return corrupt_file(path, "holds " + std::to_string(*nodes) + " nodes, its header says " + std::to_string(h->size));
  return *h->frame;
}

}  // namespace furrow::dust
