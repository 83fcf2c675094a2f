#include "furrow/mesh/mesh_io.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <vector>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <tuple>

namespace furrow::mesh {
namespace {

std::string extension(const std::string& path) {
  std::string e = std::filesystem::path(path).extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return e;
}

}  // namespace

std::string exporter_for(const std::string& path) {
  const std::string e = extension(path);
  if (e == ".obj") return "obj";
  if (e == ".ply") return "plyb";  // binary PLY: compact and exact to the float
  if (e == ".gltf") return "gltf2";
  if (e == ".glb") return "glb2";
  if (e == ".stl") return "stlb";
  return {};
}

const char* to_string(MeshPrecision precision) noexcept {
  switch (precision) {
    case MeshPrecision::kLocalFloat: return "local-float32";
    case MeshPrecision::kWorldDouble: return "world-float64";
    case MeshPrecision::kLocalFloatNodes: return "local-float32+node-translation";
    case MeshPrecision::kWorldFloat: return "world-float32";
  }
  return "unknown";
}

MeshPrecision precision_for(const std::string& path, const MeshPlacement& at) {
  if (!at.placed()) return MeshPrecision::kLocalFloat;
  const std::string e = extension(path);
  if (e == ".obj" || e == ".ply") return MeshPrecision::kWorldDouble;
  if (e == ".gltf" || e == ".glb") return MeshPrecision::kLocalFloatNodes;
  return MeshPrecision::kWorldFloat;
}

namespace {

// Area-weighted vertex normals, facing up where a vertex has no triangle.
std::vector<aiVector3D> vertex_normals(const TriMesh& m) {
  std::vector<Vec3> acc(m.vertices.size());
  for (const auto& t : m.triangles) {
    const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]];
    const double nx = (b.y - a.y) * (c.z - a.z) - (b.z - a.z) * (c.y - a.y), ny = (b.z - a.z) * (c.x - a.x) - (b.x - a.x) * (c.z - a.z),
                 nz = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    for (std::uint32_t v : t) acc[v].x += nx, acc[v].y += ny, acc[v].z += nz;
  }
  std::vector<aiVector3D> out(acc.size());
  for (std::size_t i = 0; i < acc.size(); ++i) {
    const double l = std::sqrt(acc[i].x * acc[i].x + acc[i].y * acc[i].y + acc[i].z * acc[i].z);
    out[i] = l > 0 ? aiVector3D(static_cast<float>(acc[i].x / l), static_cast<float>(acc[i].y / l), static_cast<float>(acc[i].z / l))
                   : aiVector3D(0, 0, 1);
  }
  return out;
}

Status io_error(const std::string& path) { return make_error(ErrorCode::kIo, "cannot write '" + path + "': " + std::strerror(errno)); }

// Shortest decimal that reads back as the same double.
void append_number(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

// OBJ and PLY with world positions as doubles (assimp, as Debian builds it, holds floats only).
Status write_world_doubles(const TriMesh& m, const std::string& path, const MeshPlacement& at) {
  const std::vector<aiVector3D> normals = vertex_normals(m);
  // Into PATH.partial, renamed over PATH when whole: a failed write leaves what was there.
  const std::string partial = path + ".partial";
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(partial.c_str(), "wb"), &std::fclose);
  if (!f) return io_error(path);
  struct Remove {
    const std::string& p;
    bool keep = false;
    ~Remove() {
      if (!keep) std::remove(p.c_str());
    }
  } cleanup{partial};
  std::string out;
  auto flush = [&](bool force) {
    if (!force && out.size() < (1u << 20)) return true;
    const bool ok = std::fwrite(out.data(), 1, out.size(), f.get()) == out.size();
    out.clear();
    return ok;
  };
  bool ok = true;
  if (extension(path) == ".obj") {
    out += "# furrow: world coordinates (CRS metres, 64-bit), z up\no mesh\n";
    for (std::size_t i = 0; i < m.vertices.size() && ok; ++i) {
      out += "v ";
      append_number(out, at.origin_x + m.vertices[i].x);
      out += ' ';
      append_number(out, at.origin_y + m.vertices[i].y);
      out += ' ';
      append_number(out, m.vertices[i].z);
      out += "\nvn ";
      append_number(out, static_cast<double>(normals[i].x));
      out += ' ';
      append_number(out, static_cast<double>(normals[i].y));
      out += ' ';
      append_number(out, static_cast<double>(normals[i].z));
      out += '\n';
      ok = flush(false);
    }
    for (std::size_t t = 0; t < m.triangles.size() && ok; ++t) {
      out += 'f';
      for (std::uint32_t v : m.triangles[t]) {
        const std::string k = std::to_string(v + 1);
        out += ' ';
        out += k;
        out += "//";
        out += k;
      }
      out += '\n';
      ok = flush(false);
    }
  } else {
    out += "ply\nformat binary_little_endian 1.0\ncomment furrow: world coordinates (CRS metres), z up\nelement vertex ";
    out += std::to_string(m.vertices.size());
    out += "\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face ";
    out += std::to_string(m.triangles.size());
    out += "\nproperty list uchar uint vertex_indices\nend_header\n";
    auto put = [&](const auto& v) {
      const auto u = std::bit_cast<std::array<char, sizeof v>>(v);  // little-endian hosts (x86-64, arm64)
      out.append(u.data(), u.size());
    };
    for (std::size_t i = 0; i < m.vertices.size() && ok; ++i) {
      put(at.origin_x + m.vertices[i].x);
      put(at.origin_y + m.vertices[i].y);
      put(m.vertices[i].z);
      put(normals[i].x);
      put(normals[i].y);
      put(normals[i].z);
      ok = flush(false);
    }
    for (std::size_t t = 0; t < m.triangles.size() && ok; ++t) {
      put(std::uint8_t{3});
      for (std::uint32_t v : m.triangles[t]) put(v);
      ok = flush(false);
    }
  }
  ok = ok && flush(true);
  if (!ok || std::fflush(f.get()) != 0) return io_error(path);
  if (std::fclose(f.release()) != 0) return io_error(path);
  if (std::rename(partial.c_str(), path.c_str()) != 0) return io_error(path);
  cleanup.keep = true;
  return Status::Ok();
}

aiNode* translated(double x, double y, double z) {
  auto* n = new aiNode();
  aiMatrix4x4::Translation(aiVector3D(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)), n->mTransformation);
  return n;
}

}  // namespace

Status write_mesh(const TriMesh& m, const std::string& path, const MeshPlacement& at) {
  const std::string format = exporter_for(path);
  {
    std::error_code ec;
    const auto st = std::filesystem::status(path, ec);
    if (std::filesystem::is_directory(st)) return make_error(ErrorCode::kIo, "cannot write '" + path + "': it is a folder");
    if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
      return make_error(ErrorCode::kIo, "cannot write '" + path + "': not a regular file");
  }
  if (format.empty())
    return make_error(ErrorCode::kInvalidArgument, "cannot write '" + path + "': use .obj, .ply, .gltf, .glb or .stl");
  const MeshPrecision precision = precision_for(path, at);
  if (precision == MeshPrecision::kWorldDouble) return write_world_doubles(m, path, at);
  const bool gltf = format == "gltf2" || format == "glb2";
  // The scene owns what it points to and frees it with delete / delete[].
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode();
  aiNode* holder = scene->mRootNode;
  if (gltf) {
    // glTF is y up: the root turns the z-up mesh (x, y, z) -> (x, z, -y).
    holder->mTransformation = aiMatrix4x4(1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1);
    if (precision == MeshPrecision::kLocalFloatNodes) {
      // The origin as two float translations, hi + lo: a viewer that adds them in doubles places
      // the tile to micrometres; one that uses floats is off by at most the hi part's rounding.
      const double hx = float_rounded(at.origin_x), hy = float_rounded(at.origin_y);
      aiNode* hi = translated(hx, hy, 0);
      aiNode* lo = translated(at.origin_x - hx, at.origin_y - hy, 0);
      hi->mName = "tile_origin";
      lo->mName = "tile_origin_remainder";
      holder->addChildren(1, &hi);
      hi->addChildren(1, &lo);
      holder = lo;
    }
  }
  scene->mMaterials = new aiMaterial*[1]{new aiMaterial()};
  scene->mNumMaterials = 1;
  scene->mMeshes = new aiMesh*[1]{new aiMesh()};
  scene->mNumMeshes = 1;
  holder->mMeshes = new unsigned int[1]{0};
  holder->mNumMeshes = 1;
  aiMesh* mesh = scene->mMeshes[0];
  mesh->mMaterialIndex = 0;
  mesh->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  mesh->mNumVertices = static_cast<unsigned int>(m.vertices.size());
  mesh->mVertices = new aiVector3D[m.vertices.size()];
  mesh->mNormals = new aiVector3D[m.vertices.size()];
  const std::vector<aiVector3D> normals = vertex_normals(m);
  const double ox = precision == MeshPrecision::kWorldFloat ? at.origin_x : 0, oy = precision == MeshPrecision::kWorldFloat ? at.origin_y : 0;
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    mesh->mVertices[i] =
        aiVector3D(static_cast<float>(ox + m.vertices[i].x), static_cast<float>(oy + m.vertices[i].y), static_cast<float>(m.vertices[i].z));
    mesh->mNormals[i] = normals[i];
  }
  mesh->mNumFaces = static_cast<unsigned int>(m.triangles.size());
  mesh->mFaces = new aiFace[m.triangles.size()];
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    aiFace& f = mesh->mFaces[t];
    f.mNumIndices = 3;
    f.mIndices = new unsigned int[3]{m.triangles[t][0], m.triangles[t][1], m.triangles[t][2]};
  }
  // assimp writes into a folder of its own beside PATH (a glTF's .bin and an OBJ's .mtl come
  // with it, named after PATH), and what it wrote is renamed into place once whole: a failed
  // write leaves what was there.
  namespace fs = std::filesystem;
  const fs::path target(path);
  std::string stage_name(1, '.');
  stage_name.append(target.filename().string()).append(".partial");
  const fs::path stage = target.parent_path() / stage_name;
  std::error_code ec;
  if (fs::is_directory(fs::status(target, ec))) return make_error(ErrorCode::kIo, "cannot write '" + path + "': it is a folder");
  if (fs::is_directory(fs::symlink_status(stage, ec))) fs::remove_all(stage, ec);  // a stage a killed write left
  if (!fs::create_directory(stage, ec))
    return make_error(ErrorCode::kIo, "cannot write '" + path + "': cannot make " + stage.string() + ": " + (ec ? ec.message() : "something is in the way"));
  struct RemoveStage {
    const fs::path& p;
    ~RemoveStage() {
      std::error_code ignored;
      fs::remove_all(p, ignored);
    }
  } cleanup{stage};
  Assimp::Exporter exporter;
  if (exporter.Export(scene.get(), format, (stage / target.filename()).string()) != AI_SUCCESS) {
    std::string why = exporter.GetErrorString();
    if (why.empty()) why = "assimp could not write it";
    std::replace(why.begin(), why.end(), '\n', ' ');
    return make_error(ErrorCode::kIo, "cannot write '" + path + "': " + why);
  }
  // The companions first, the file that names them last; the companions they replace are kept
  // in the stage (as "was.NAME") until the file is in place, and put back if it cannot be.
  auto fail = [&](const std::error_code& why) { return make_error(ErrorCode::kIo, "cannot write '" + path + "': " + why.message()); };
  std::vector<fs::path> companions;
  fs::directory_iterator it(stage, ec);
  if (ec) return fail(ec);
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) return fail(ec);
    if (it->path().filename() != target.filename()) companions.push_back(it->path().filename());
  }
  if (ec) return fail(ec);
  const fs::path folder = target.parent_path();
  std::vector<fs::path> kept, placed;
  auto undo = [&] {
    std::error_code ignored;
    for (const fs::path& name : placed) fs::remove(folder / name, ignored);
    for (const fs::path& name : kept) fs::rename(stage / ("was." + name.string()), folder / name, ignored);
  };
  for (const fs::path& name : companions) {
    if (fs::exists(fs::symlink_status(folder / name, ec))) {
      fs::rename(folder / name, stage / ("was." + name.string()), ec);
      if (ec) return undo(), fail(ec);
      kept.push_back(name);
    }
    fs::rename(stage / name, folder / name, ec);
    if (ec) return undo(), fail(ec);
    placed.push_back(name);
  }
  fs::rename(stage / target.filename(), target, ec);
  if (ec) return undo(), fail(ec);
  return Status::Ok();
}

namespace {

// assimp's OBJ parser reads "nan" as no number and takes the next token for it (a vertex silently
// moved, a triangle gone degenerate): every vertex line's three coordinates are checked first.
Status check_obj_vertices(const std::string& path) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!f) return make_error(ErrorCode::kIo, "cannot read '" + path + "': " + std::strerror(errno));
  std::string line;
  std::uint64_t number = 0;
  for (int c = 0; c != EOF;) {
    line.clear();
    while ((c = getc_unlocked(f.get())) != EOF && c != '\n') line.push_back(static_cast<char>(c));  // one thread: no lock per byte
    ++number;
    if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
    const char* p = line.data() + 2;
    const char* end = std::find(line.data(), line.data() + line.size(), '#');  // a comment ends the line
    const std::string at = "cannot read '" + path + "': line " + std::to_string(number) + ": ";
    int count = 0;
    for (;; ++count) {
      while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
      if (p == end) break;
      const char* token = p;
      while (p < end && *p != ' ' && *p != '\t' && *p != '\r') ++p;
      if (count >= 3) continue;  // w, or a colour: only counted
      double v = 0;
      const bool plus = *token == '+';  // from_chars takes no '+'
      const char* digits = plus ? token + 1 : token;
      const bool two_signs = plus && digits < p && (*digits == '+' || *digits == '-');
      const auto r = two_signs ? std::from_chars_result{digits, std::errc::invalid_argument} : std::from_chars(digits, p, v);
      if (digits == p || r.ec != std::errc{} || r.ptr != p || !std::isfinite(v))
        return make_error(ErrorCode::kCorrupt, at + "vertex coordinate '" + std::string(token, p).substr(0, 32) + "' is not a finite number");
    }
    // assimp makes no vertex of another count, and every later face index then points one off.
    if (count != 3 && count != 4 && count != 6)
      return make_error(ErrorCode::kCorrupt, at + "a vertex has " + std::to_string(count) + " numbers (3, 4 with w, or 6 with a colour)");
  }
  return Status::Ok();
}

}  // namespace

Result<TriMesh> read_mesh(const std::string& path) {
  if (auto st = check_input_file(path); !st) return make_error(st.error().code, "cannot read mesh " + st.error().message);
  Assimp::Importer importer;
  const std::string e = extension(path);
  if (e == ".obj") FURROW_TRY(check_obj_vertices(path));
  unsigned int flags = aiProcess_JoinIdenticalVertices;
  if (e != ".ply") flags |= aiProcess_Triangulate;  // Debian's assimp asserts on triangulating its own binary PLY
  if (e == ".gltf" || e == ".glb") flags &= ~static_cast<unsigned int>(aiProcess_JoinIdenticalVertices);
  const aiScene* scene = importer.ReadFile(path, flags);
  if (scene == nullptr) {
    std::string why = importer.GetErrorString();
    if (why.empty()) why = "assimp could not parse it";
    std::replace(why.begin(), why.end(), '\n', ' ');
    return make_error(ErrorCode::kCorrupt, "cannot read '" + path + "': " + why);
  }
  TriMesh out;
  std::map<std::tuple<float, float, float>, std::uint32_t> weld;
  for (unsigned int k = 0; k < scene->mNumMeshes; ++k) {
    const aiMesh* mesh = scene->mMeshes[k];
    std::vector<std::uint32_t> id(mesh->mNumVertices);
    for (unsigned int i = 0; i < mesh->mNumVertices; ++i) {
      const aiVector3D& p = mesh->mVertices[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        return make_error(ErrorCode::kCorrupt, "cannot read '" + path + "': a vertex is not a finite number");
      auto [it, fresh] = weld.try_emplace(std::make_tuple(p.x, p.y, p.z), static_cast<std::uint32_t>(out.vertices.size()));
      if (fresh) out.vertices.push_back({static_cast<double>(p.x), static_cast<double>(p.y), static_cast<double>(p.z)});
      id[i] = it->second;
    }
    for (unsigned int f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      out.triangles.push_back({id[face.mIndices[0]], id[face.mIndices[1]], id[face.mIndices[2]]});
    }
  }
  if (out.triangles.empty()) return make_error(ErrorCode::kCorrupt, "cannot read '" + path + "': it holds no triangles");
  return out;
}

}  // namespace furrow::mesh
