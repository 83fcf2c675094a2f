#include "furrow/tracks/mesh_io.h"

#include <assimp/Exporter.hpp>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <tuple>

namespace furrow::tracks {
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

Status write_mesh(const TriMesh& m, const std::string& path) {
  const std::string format = exporter_for(path);
  if (format.empty())
    return make_error(ErrorCode::kInvalidArgument, "cannot write '" + path + "': use .obj, .ply, .gltf, .glb or .stl");
  // The scene owns what it points to and frees it with delete / delete[].
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode();
  scene->mMaterials = new aiMaterial*[1]{new aiMaterial()};
  scene->mNumMaterials = 1;
  scene->mMeshes = new aiMesh*[1]{new aiMesh()};
  scene->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned int[1]{0};
  scene->mRootNode->mNumMeshes = 1;
  aiMesh* mesh = scene->mMeshes[0];
  mesh->mMaterialIndex = 0;
  mesh->mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  mesh->mNumVertices = static_cast<unsigned int>(m.vertices.size());
  mesh->mVertices = new aiVector3D[m.vertices.size()];
  mesh->mNormals = new aiVector3D[m.vertices.size()];
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    mesh->mVertices[i] = aiVector3D(static_cast<float>(m.vertices[i].x), static_cast<float>(m.vertices[i].y), static_cast<float>(m.vertices[i].z));
    mesh->mNormals[i] = aiVector3D(0, 0, 0);
  }
  mesh->mNumFaces = static_cast<unsigned int>(m.triangles.size());
  mesh->mFaces = new aiFace[m.triangles.size()];
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    aiFace& f = mesh->mFaces[t];
    f.mNumIndices = 3;
    f.mIndices = new unsigned int[3]{m.triangles[t][0], m.triangles[t][1], m.triangles[t][2]};
    const Vec3 &a = m.vertices[m.triangles[t][0]], &b = m.vertices[m.triangles[t][1]], &c = m.vertices[m.triangles[t][2]];
    const double nx = (b.y - a.y) * (c.z - a.z) - (b.z - a.z) * (c.y - a.y), ny = (b.z - a.z) * (c.x - a.x) - (b.x - a.x) * (c.z - a.z),
                 nz = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    for (std::uint32_t v : m.triangles[t])
      mesh->mNormals[v] += aiVector3D(static_cast<float>(nx), static_cast<float>(ny), static_cast<float>(nz));
  }
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    aiVector3D& n = mesh->mNormals[i];
    const float l = n.Length();
    n = l > 0 ? n / l : aiVector3D(0, 0, 1);
  }
  Assimp::Exporter exporter;
  if (exporter.Export(scene.get(), format, path) != AI_SUCCESS) {
    std::string why = exporter.GetErrorString();
    if (why.empty()) why = "assimp could not write it";
    return make_error(ErrorCode::kIo, "cannot write '" + path + "': " + why);
  }
  return Status::Ok();
}

Result<TriMesh> read_mesh(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return make_error(ErrorCode::kNotFound, "cannot read '" + path + "': no such file");
  Assimp::Importer importer;
  const std::string e = extension(path);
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
      if (fresh) out.vertices.push_back({p.x, p.y, p.z});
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

}  // namespace furrow::tracks
