#include "furrow/render/terrain_renderer.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "gl.h"

namespace furrow::render {

// Generated at build time from shaders/: the baked sources.
const char* baked_shader(const std::string& name);

std::string shader_source(const std::string& name) {
  if (const char* dir = std::getenv("FURROW_SHADER_DIR")) {
    std::ifstream in(std::string(dir) + "/" + name);
    if (in) {
      std::stringstream ss;
      ss << in.rdbuf();
      return ss.str();
    }
  }
  const char* baked = baked_shader(name);
  return baked ? baked : "";
}

namespace {

using Clock = std::chrono::steady_clock;

// Camera-relative view-projection: eye at the origin, z up, reversed-Z infinite projection
// (depth = near / distance, with glClipControl zero-to-one): depth precision where it matters.
Eigen::Matrix4f view_projection(const Camera& c) {
  const double cp = std::cos(c.pitch_rad), sp = std::sin(c.pitch_rad);
  const Eigen::Vector3d f(cp * std::cos(c.yaw_rad), cp * std::sin(c.yaw_rad), sp);
  const Eigen::Vector3d s = f.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d u = s.cross(f);
  Eigen::Matrix4d view = Eigen::Matrix4d::Identity();
  view.block<1, 3>(0, 0) = s.transpose();
  view.block<1, 3>(1, 0) = u.transpose();
  view.block<1, 3>(2, 0) = -f.transpose();
  const double aspect = static_cast<double>(c.width) / c.height;
  const double g = 1.0 / std::tan(c.fov_y_rad / 2);
  const double near_m = 0.5;
  Eigen::Matrix4d proj = Eigen::Matrix4d::Zero();
  proj(0, 0) = g / aspect;
  proj(1, 1) = g;
  proj(2, 3) = near_m;
  proj(3, 2) = -1.0;
  return (proj * view).cast<float>();
}

struct MeshBuffers {
  gl::VertexArray vao;
  gl::Buffer vbo, ibo;
  GLsizei vertices = 0, indices = 0;
  std::vector<lod::LevelMesh::Block> blocks;
};

// Whether a box (camera-relative corners) can be seen: not all corners outside one clip plane.
bool box_visible(const Eigen::Matrix4f& vp, const float lo[3], const float hi[3]) {
  int outside[5] = {0, 0, 0, 0, 0};
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector4f p = vp * Eigen::Vector4f(c & 1 ? hi[0] : lo[0], c & 2 ? hi[1] : lo[1], c & 4 ? hi[2] : lo[2], 1.0f);
    outside[0] += p.x() < -p.w();
    outside[1] += p.x() > p.w();
    outside[2] += p.y() < -p.w();
    outside[3] += p.y() > p.w();
    outside[4] += p.z() > p.w();  // behind the near plane (reversed-Z: depth = near / distance)
  }
  for (int k : outside)
    if (k == 8) return false;
  return true;
}

}  // namespace

struct TerrainRenderer::Impl {
  std::uint32_t width = 0, height = 0, n = 0;
  gl::Framebuffer fbo;
  gl::Renderbuffer colour, depth;
  gl::Program terrain, capture, mesh_program, dust_program, sea_program, object_program, track_program;
  // Pipeline statistics of each terrain frame, where the driver has them (GL 4.6 or
  // ARB_pipeline_statistics_query): the vertex and fragment shader invocations.
  gl::Query vertex_invocations, fragment_invocations;
  struct TrackTile {
    MeshBuffers buffers;
    std::vector<TrackTileMesh::Block> blocks;  // relative to the origin
    double origin[3] = {0, 0, 0};
    double rect[4] = {0, 0, 0, 0};
    double cell_m[2] = {1, 1};                                // the mask's cell [m]
    std::array<std::uint32_t, TrackTileMesh::kCells> mask{};  // the cells the mesh draws
    // Whether the mesh draws any cell that the rectangle (local metres) overlaps.
    bool meshes_any(double x0, double y0, double x1, double y1) const {
      if (x1 < rect[0] || x0 > rect[2] || y1 < rect[1] || y0 > rect[3]) return false;
      auto cell = [](double v, double size) {
        return static_cast<std::uint32_t>(std::clamp(std::floor(v / size), 0.0, double{TrackTileMesh::kCells - 1}));
      };
      const std::uint32_t cx0 = cell(x0 - rect[0], cell_m[0]), cx1 = cell(x1 - rect[0], cell_m[0]);
      const std::uint32_t cy0 = cell(y0 - rect[1], cell_m[1]), cy1 = cell(y1 - rect[1], cell_m[1]);
      const std::uint32_t bits = static_cast<std::uint32_t>((std::uint64_t{2} << cx1) - (std::uint64_t{1} << cx0));
      for (std::uint32_t cy = cy0; cy <= cy1; ++cy)
        if ((mask[cy] & bits) != 0) return true;
      return false;
    }
    float fade = 0;
    bool tread_normals = false;
    std::uint64_t bytes = 0;
  };
  std::map<std::uint64_t, TrackTile> track_tiles;
  gl::Texture tread;  // set_tread_pattern's heights (R32F, bilinear, repeating along the travel)
  float tread_period_m = 0.3f;
  std::uint32_t tread_across = 1, tread_along = 1;
  TrackDrawStats track_stats;
  MeshBuffers dust, sea, objects;
  bool seabed = false;  // a sea surface is drawn: the terrain shows the sea floor
  std::optional<std::array<double, 4>> region;  // set_region
  // Per level: the heights, n x n floats, toroidal, in a storage buffer the vertex shader reads
  // (plain loads: llvmpipe's vertex texture fetches cost some 150 ns each, on one thread).
  std::vector<gl::Buffer> heights;
  // Per level, toroidal as the heights, made on upload from the clipmap: the height gradient
  // (central differences, RG32F: the fragment shader's normal in one fetch instead of four,
  // the same after bilinear filtering) and the trails' tint (R8: the share of each sample's
  // footprint that is rut, times its depth up to 3 cm; one fetch, none on a level without).
  struct Shading {
    gl::Texture gradient, tint;
    std::vector<float> gradient_texels;  // n x n x 2
    std::vector<std::uint8_t> tint_texels;
    std::size_t tinted = 0;  // texels with a tint: none, and the shader skips the fetch
  };
  std::vector<Shading> shading;
  std::map<std::tuple<bool, std::int64_t, std::int64_t>, MeshBuffers> meshes;
  MeshBuffers brute;
  float max_height = 1000;
  tdb::WorldMeta meta;

  MeshBuffers& mesh_for(const std::optional<lod::IRect>& hole) {
    const auto key = std::make_tuple(hole.has_value(), hole ? hole->x0 : 0, hole ? hole->y0 : 0);
    auto it = meshes.find(key);
    if (it != meshes.end()) return it->second;
    const lod::LevelMesh m = lod::build_level_mesh(n, hole);
    MeshBuffers b;
    b.vao = gl::make_vertex_array();
    b.vbo = gl::make_buffer();
    b.ibo = gl::make_buffer();
    glNamedBufferStorage(b.vbo.get(), static_cast<GLsizeiptr>(m.vertices.size() * sizeof(std::int32_t)), m.vertices.data(), 0);
    glNamedBufferStorage(b.ibo.get(), static_cast<GLsizeiptr>(m.indices.size() * sizeof(std::uint32_t)), m.indices.data(), 0);
    glVertexArrayVertexBuffer(b.vao.get(), 0, b.vbo.get(), 0, 2 * sizeof(std::int32_t));
    glVertexArrayElementBuffer(b.vao.get(), b.ibo.get());
    glEnableVertexArrayAttrib(b.vao.get(), 0);
    glVertexArrayAttribIFormat(b.vao.get(), 0, 2, GL_INT, 0);
    glVertexArrayAttribBinding(b.vao.get(), 0, 0);
    b.vertices = static_cast<GLsizei>(m.vertices.size() / 2);
    b.indices = static_cast<GLsizei>(m.indices.size());
    b.blocks = m.blocks;
    return meshes.emplace(key, std::move(b)).first->second;
  }

  void set_level_uniforms(GLuint p, const lod::Clipmap& c, std::uint32_t l, const Camera& cam) {
    const lod::ClipLevel& lv = c.level(l);
    const tdb::WorldMeta& m = c.meta();
    const lod::CameraOrigin origin = lod::camera_origin(m, cam.x_m, cam.y_m);
    const bool parent = l + 1 < c.levels() && c.level(l + 1).valid;
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, heights[l].get());
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, heights[parent ? l + 1 : l].get());
    // The gradients and the trails' tint, this level's and the parent's (blended as the heights are).
    const Shading& own = shading[l];
    const Shading& up = shading[parent ? l + 1 : l];
    glBindTextureUnit(2, own.gradient.get());
    glProgramUniform1i(p, glGetUniformLocation(p, "u_gradient"), 2);
    glBindTextureUnit(3, up.gradient.get());
    glProgramUniform1i(p, glGetUniformLocation(p, "u_parent_gradient"), 3);
    glBindTextureUnit(4, own.tint.get());
    glProgramUniform1i(p, glGetUniformLocation(p, "u_tint"), 4);
    glBindTextureUnit(5, up.tint.get());
    glProgramUniform1i(p, glGetUniformLocation(p, "u_parent_tint"), 5);
    glProgramUniform1i(p, glGetUniformLocation(p, "u_has_tint"), own.tinted > 0 || (parent && up.tinted > 0) ? 1 : 0);
    glProgramUniform2i(p, glGetUniformLocation(p, "u_origin"), static_cast<GLint>(lv.origin_i), static_cast<GLint>(lv.origin_j));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_n"), static_cast<GLint>(c.n()));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_half"), static_cast<GLint>(c.half()));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_tw"), static_cast<GLint>(c.transition_width()));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_level_index"), static_cast<GLint>(l));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_has_parent"), parent ? 1 : 0);
    glProgramUniform2f(p, glGetUniformLocation(p, "u_cam_mod"), static_cast<float>(std::fmod(cam.x_m, 4096.0)),
                       static_cast<float>(std::fmod(cam.y_m, 4096.0)));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_mesh"), 0);
    glProgramUniform2i(p, glGetUniformLocation(p, "u_cam_h"), static_cast<GLint>(origin.hx), static_cast<GLint>(origin.hy));
    glProgramUniform2f(p, glGetUniformLocation(p, "u_cam_frac"), static_cast<float>(origin.fx_m), static_cast<float>(origin.fy_m));
    glProgramUniform2f(p, glGetUniformLocation(p, "u_half_spacing"), static_cast<float>(m.spacing_x_m / 2),
                       static_cast<float>(m.spacing_y_m / 2));
    glProgramUniform1f(p, glGetUniformLocation(p, "u_cam_z"), static_cast<float>(cam.z_m));
    glProgramUniform1f(p, glGetUniformLocation(p, "u_sea_level"), static_cast<float>(m.sea_level_m));
    glProgramUniform1i(p, glGetUniformLocation(p, "u_seabed"), seabed ? 1 : 0);
    const Eigen::Matrix4f vp = view_projection(cam);
    glProgramUniformMatrix4fv(p, glGetUniformLocation(p, "u_view_proj"), 1, GL_FALSE, vp.data());
  }

  void set_shading_uniforms(GLuint p, const tdb::WorldMeta& m) {
    glProgramUniform1f(p, glGetUniformLocation(p, "u_sea_level"), static_cast<float>(m.sea_level_m));
    glProgramUniform1f(p, glGetUniformLocation(p, "u_max_height"), max_height);
    const Eigen::Vector3f sun = Eigen::Vector3f(0.55f, 0.35f, 0.6f).normalized();
    glProgramUniform3f(p, glGetUniformLocation(p, "u_sun"), sun.x(), sun.y(), sun.z());
    glProgramUniform3f(p, glGetUniformLocation(p, "u_sky"), kSky[0], kSky[1], kSky[2]);
    // Aerial perspective scaled to the world: far terrain fades into the sky.
    const double extent = std::max((m.width - 1) * m.spacing_x_m, (m.height - 1) * m.spacing_y_m);
    glProgramUniform1f(p, glGetUniformLocation(p, "u_fog_distance"), static_cast<float>(std::clamp(1.2 * extent, 6000.0, 80000.0)));
    const int soil = m.default_soil == "mud" ? 1 : m.default_soil == "sand" ? 2 : m.default_soil == "snow" ? 3 : 0;
    glProgramUniform1i(p, glGetUniformLocation(p, "u_soil"), soil);
    glProgramUniform1i(p, glGetUniformLocation(p, "u_seabed"), seabed ? 1 : 0);
  }

  // Uploads interleaved float vertices (attributes of the given sizes) and triangles.
  static void upload_mesh(MeshBuffers& b, std::span<const float> vertices, std::span<const std::uint32_t> indices,
                          std::initializer_list<GLint> sizes) {
    GLint stride = 0;
    for (GLint n : sizes) stride += n;
    b.vao = gl::make_vertex_array();
    b.vbo = gl::make_buffer();
    b.ibo = gl::make_buffer();
    glNamedBufferStorage(b.vbo.get(), static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(), 0);
    glNamedBufferStorage(b.ibo.get(), static_cast<GLsizeiptr>(indices.size() * sizeof(std::uint32_t)), indices.data(), 0);
    glVertexArrayVertexBuffer(b.vao.get(), 0, b.vbo.get(), 0, stride * static_cast<GLint>(sizeof(float)));
    glVertexArrayElementBuffer(b.vao.get(), b.ibo.get());
    GLuint a = 0;
    GLuint offset = 0;
    for (GLint n : sizes) {
      glEnableVertexArrayAttrib(b.vao.get(), a);
      glVertexArrayAttribFormat(b.vao.get(), a, n, GL_FLOAT, GL_FALSE, offset * sizeof(float));
      glVertexArrayAttribBinding(b.vao.get(), a, 0);
      offset += static_cast<GLuint>(n);
      ++a;
    }
  }

  // Over the frame drawn so far: its framebuffer, reversed depth.
  void continue_frame() {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo.get());
    glViewport(0, 0, static_cast<GLsizei>(width), static_cast<GLsizei>(height));
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_GREATER);
  }

  void begin_frame() {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo.get());
    glViewport(0, 0, static_cast<GLsizei>(width), static_cast<GLsizei>(height));
    glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_GREATER);
    glEnable(GL_CULL_FACE);
    glCullFace(GL_BACK);
    glClearColor(kSky[0], kSky[1], kSky[2], 1.0f);
    glClearDepth(0.0);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  }
};

TerrainRenderer::TerrainRenderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TerrainRenderer::~TerrainRenderer() = default;

Result<std::unique_ptr<TerrainRenderer>> TerrainRenderer::create(const lod::Clipmap& clipmap, std::uint32_t width,
                                                                 std::uint32_t height) {
  if (width == 0 || height == 0 || width > 16384 || height > 16384)
    return make_error(ErrorCode::kInvalidArgument, "frame size must be 1..16384 on each side");
  auto impl = std::make_unique<Impl>();
  impl->width = width;
  impl->height = height;
  impl->n = clipmap.n();
  impl->meta = clipmap.meta();
  auto vs = gl::compile(GL_VERTEX_SHADER, shader_source("terrain.vert"), "terrain.vert");
  if (!vs) return std::move(vs).error();
  auto fs = gl::compile(GL_FRAGMENT_SHADER, shader_source("terrain.frag"), "terrain.frag");
  if (!fs) return std::move(fs).error();
  auto mvs = gl::compile(GL_VERTEX_SHADER, shader_source("mesh.vert"), "mesh.vert");
  if (!mvs) return std::move(mvs).error();
  auto terrain = gl::link({&*vs, &*fs});
  if (!terrain) return std::move(terrain).error();
  auto capture = gl::link({&*vs}, {"v_rel"});
  if (!capture) return std::move(capture).error();
  auto mesh = gl::link({&*mvs, &*fs});
  if (!mesh) return std::move(mesh).error();
  // A program of a vertex and a fragment shader of these names.
  auto program = [](const char* vert, const char* frag) -> Result<gl::Program> {
    auto v = gl::compile(GL_VERTEX_SHADER, shader_source(vert), vert);
    if (!v) return std::move(v).error();
    auto f = gl::compile(GL_FRAGMENT_SHADER, shader_source(frag), frag);
    if (!f) return std::move(f).error();
    return gl::link({&*v, &*f});
  };
  auto dust = program("dust.vert", "dust.frag");
  if (!dust) return std::move(dust).error();
  auto sea = program("sea.vert", "sea.frag");
  if (!sea) return std::move(sea).error();
  auto object = program("object.vert", "object.frag");
  if (!object) return std::move(object).error();
  auto tvs = gl::compile(GL_VERTEX_SHADER, shader_source("track.vert"), "track.vert");
  if (!tvs) return std::move(tvs).error();
  auto track = gl::link({&*tvs, &*fs});  // the terrain's fragment shader: one shading for both
  if (!track) return std::move(track).error();
  impl->track_program = std::move(*track);
  impl->sea_program = std::move(*sea);
  impl->object_program = std::move(*object);
  impl->dust_program = std::move(*dust);
  impl->terrain = std::move(*terrain);
  impl->capture = std::move(*capture);
  impl->mesh_program = std::move(*mesh);
  {
    GLint count = 0, major = 0, minor = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &count);
    glGetIntegerv(GL_MAJOR_VERSION, &major);
    glGetIntegerv(GL_MINOR_VERSION, &minor);
    bool statistics = major > 4 || (major == 4 && minor >= 6);
    for (GLint k = 0; k < count && !statistics; ++k)
      statistics = std::strcmp(reinterpret_cast<const char*>(glGetStringi(GL_EXTENSIONS, static_cast<GLuint>(k))), "GL_ARB_pipeline_statistics_query") == 0;
    if (statistics) {  // named, not created: Mesa 22's glCreateQueries refuses these targets
      GLuint ids[2] = {0, 0};
      glGenQueries(2, ids);
      impl->vertex_invocations = gl::Query(ids[0]);
      impl->fragment_invocations = gl::Query(ids[1]);
    }
  }

  impl->fbo = gl::make_framebuffer();
  impl->colour = gl::make_renderbuffer();
  impl->depth = gl::make_renderbuffer();
  glNamedRenderbufferStorage(impl->colour.get(), GL_RGBA8, static_cast<GLsizei>(width), static_cast<GLsizei>(height));
  glNamedRenderbufferStorage(impl->depth.get(), GL_DEPTH_COMPONENT32F, static_cast<GLsizei>(width), static_cast<GLsizei>(height));
  glNamedFramebufferRenderbuffer(impl->fbo.get(), GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, impl->colour.get());
  glNamedFramebufferRenderbuffer(impl->fbo.get(), GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, impl->depth.get());
  if (glCheckNamedFramebufferStatus(impl->fbo.get(), GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    return make_error(ErrorCode::kIo, "the framebuffer is incomplete");

  // Per level the heights' storage buffer and two n x n textures, filtered by the fragment
  // shader, whose repeat wrap makes the toroidal addressing free.
  auto level_texture = [n = static_cast<GLsizei>(impl->n)](GLenum format) {
    gl::Texture t = gl::make_texture(GL_TEXTURE_2D);
    glTextureStorage2D(t.get(), 1, format, n, n);
    glTextureParameteri(t.get(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(t.get(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTextureParameteri(t.get(), GL_TEXTURE_WRAP_S, GL_REPEAT);
    glTextureParameteri(t.get(), GL_TEXTURE_WRAP_T, GL_REPEAT);
    return t;
  };
  for (std::uint32_t l = 0; l < clipmap.levels(); ++l) {
    gl::Buffer h = gl::make_buffer();
    glNamedBufferStorage(h.get(), static_cast<GLsizeiptr>(std::size_t{impl->n} * impl->n * sizeof(float)), nullptr, GL_DYNAMIC_STORAGE_BIT);
    impl->heights.push_back(std::move(h));
    Impl::Shading s;
    s.gradient = level_texture(GL_RG32F);
    s.tint = level_texture(GL_R8);
    s.gradient_texels.assign(std::size_t{impl->n} * impl->n * 2, 0.0f);
    s.tint_texels.assign(std::size_t{impl->n} * impl->n, 0);
    impl->shading.push_back(std::move(s));
  }
  return std::unique_ptr<TerrainRenderer>(new TerrainRenderer(std::move(impl)));
}

void TerrainRenderer::set_max_height(double max_m) { impl_->max_height = static_cast<float>(max_m); }
void TerrainRenderer::set_sea_surface(bool drawn) { impl_->seabed = drawn; }
void TerrainRenderer::set_region(const std::optional<std::array<double, 4>>& region) { impl_->region = region; }

void TerrainRenderer::set_track_tile(const TrackTileMesh& t) {
  Impl::TrackTile tile;
  if (!t.vertices.empty() && !t.indices.empty()) Impl::upload_mesh(tile.buffers, t.vertices, t.indices, {3, 3, 1, 4, 2});
  tile.tread_normals = t.tread_normals;
  tile.buffers.indices = static_cast<GLsizei>(t.indices.size());
  tile.blocks = t.blocks;
  if (tile.blocks.empty() && !t.indices.empty()) {  // one block of everything, boxed
    TrackTileMesh::Block b;
    b.count = static_cast<std::uint32_t>(t.indices.size());
    for (int k = 0; k < 3; ++k) b.lo[k] = -1e30f, b.hi[k] = 1e30f;
    tile.blocks.push_back(b);
  }
  tile.origin[0] = t.origin_x_m, tile.origin[1] = t.origin_y_m, tile.origin[2] = t.origin_z_m;
  tile.rect[0] = t.x0_m, tile.rect[1] = t.y0_m, tile.rect[2] = t.x1_m, tile.rect[3] = t.y1_m;
  tile.cell_m[0] = t.cell_x_m > 0 ? t.cell_x_m : 1.0, tile.cell_m[1] = t.cell_y_m > 0 ? t.cell_y_m : 1.0;
  tile.mask = t.mask;
  tile.bytes = t.vertices.size() * sizeof(float) + t.indices.size() * sizeof(std::uint32_t);
  auto it = impl_->track_tiles.find(t.key);
  if (it != impl_->track_tiles.end()) tile.fade = it->second.fade;
  impl_->track_tiles[t.key] = std::move(tile);
}

void TerrainRenderer::drop_track_tile(std::uint64_t key) { impl_->track_tiles.erase(key); }

void TerrainRenderer::set_tread_pattern(std::uint32_t across, std::uint32_t along, std::span<const float> heights, double period_m) {
  if (across == 0 || along == 0 || heights.size() != std::size_t{across} * along || !(period_m > 0)) {
    impl_->tread = {};
    return;
  }
  impl_->tread = gl::make_texture(GL_TEXTURE_2D);
  glTextureStorage2D(impl_->tread.get(), 1, GL_R32F, static_cast<GLsizei>(across), static_cast<GLsizei>(along));
  glTextureSubImage2D(impl_->tread.get(), 0, 0, 0, static_cast<GLsizei>(across), static_cast<GLsizei>(along), GL_RED, GL_FLOAT, heights.data());
  glTextureParameteri(impl_->tread.get(), GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTextureParameteri(impl_->tread.get(), GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTextureParameteri(impl_->tread.get(), GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTextureParameteri(impl_->tread.get(), GL_TEXTURE_WRAP_T, GL_REPEAT);
  impl_->tread_period_m = static_cast<float>(period_m);
  impl_->tread_across = across, impl_->tread_along = along;
}

void TerrainRenderer::set_track_fade(std::uint64_t key, float fade) {
  auto it = impl_->track_tiles.find(key);
  if (it != impl_->track_tiles.end()) it->second.fade = std::clamp(fade, 0.0f, 1.0f);
}

TrackDrawStats TerrainRenderer::track_stats() const {
  TrackDrawStats s = impl_->track_stats;
  s.tiles_resident = static_cast<std::uint32_t>(impl_->track_tiles.size());
  s.bytes = 0;
  for (const auto& [key, t] : impl_->track_tiles) s.bytes += t.bytes;
  return s;
}

FrameStats TerrainRenderer::render_sea(std::span<const float> vertices, std::span<const std::uint32_t> indices, const Camera& cam) {
  FrameStats st;
  if (vertices.size() < 21 || indices.size() < 3) return st;
  const auto t0 = Clock::now();
  Impl::upload_mesh(impl_->sea, vertices, indices, {3, 3, 1});
  st.upload_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const auto t1 = Clock::now();
  impl_->continue_frame();
  glDisable(GL_CULL_FACE);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  const GLuint p = impl_->sea_program.get();
  glUseProgram(p);
  glProgramUniformMatrix4fv(p, glGetUniformLocation(p, "u_view_proj"), 1, GL_FALSE, view_projection(cam).data());
  impl_->set_shading_uniforms(p, impl_->meta);
  glBindVertexArray(impl_->sea.vao.get());
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(indices.size()), GL_UNSIGNED_INT, nullptr);
  glDisable(GL_BLEND);
  glEnable(GL_CULL_FACE);
  glFinish();
  st.triangles = indices.size() / 3;
  st.draws = 1;
  st.render_ms = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  return st;
}

FrameStats TerrainRenderer::render_objects(std::span<const float> vertices, std::span<const std::uint32_t> indices, const Camera& cam,
                                           const std::array<float, 3>& colour) {
  FrameStats st;
  if (vertices.size() < 18 || indices.size() < 3) return st;
  const auto t0 = Clock::now();
  Impl::upload_mesh(impl_->objects, vertices, indices, {3, 3});
  st.upload_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const auto t1 = Clock::now();
  impl_->continue_frame();
  glDisable(GL_CULL_FACE);
  const GLuint p = impl_->object_program.get();
  glUseProgram(p);
  glProgramUniformMatrix4fv(p, glGetUniformLocation(p, "u_view_proj"), 1, GL_FALSE, view_projection(cam).data());
  impl_->set_shading_uniforms(p, impl_->meta);
  glProgramUniform3f(p, glGetUniformLocation(p, "u_colour"), colour[0], colour[1], colour[2]);
  glBindVertexArray(impl_->objects.vao.get());
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(indices.size()), GL_UNSIGNED_INT, nullptr);
  glEnable(GL_CULL_FACE);
  glFinish();
  st.triangles = indices.size() / 3;
  st.draws = 1;
  st.render_ms = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  return st;
}

void TerrainRenderer::upload(lod::Clipmap& clipmap) {
  const std::int64_t N = impl_->n;
  auto mod = [N](std::int64_t a) { const std::int64_t m = a % N; return m < 0 ? m + N : m; };
  // A rect of level samples lands in up to four texel rects of a toroidal texture: each uploaded
  // from the level's own toroidal array (row length N).
  auto upload_rect = [&](GLuint texture, const lod::IRect& r, GLenum format, GLenum type, const void* texels, std::size_t texel_bytes) {
    for (std::int64_t y = r.y0; y <= r.y1;) {
      const std::int64_t ty = mod(y), h = std::min(r.y1 - y + 1, N - ty);
      for (std::int64_t x = r.x0; x <= r.x1;) {
        const std::int64_t tx = mod(x), w = std::min(r.x1 - x + 1, N - tx);
        glTextureSubImage2D(texture, 0, static_cast<GLint>(tx), static_cast<GLint>(ty), static_cast<GLsizei>(w), static_cast<GLsizei>(h), format,
                            type, static_cast<const std::uint8_t*>(texels) + static_cast<std::size_t>(ty * N + tx) * texel_bytes);
        x += w;
      }
      y += h;
    }
  };
  glPixelStorei(GL_UNPACK_ROW_LENGTH, static_cast<GLint>(N));
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  for (std::uint32_t l = 0; l < clipmap.levels(); ++l) {
    const std::vector<lod::IRect> dirty = clipmap.take_dirty(l);
    const lod::ClipLevel& lv = clipmap.level(l);
    Impl::Shading& sh = impl_->shading[l];
    const double f = std::ldexp(1.0, static_cast<int>(l));
    const auto gx = static_cast<float>(1.0 / (2 * impl_->meta.spacing_x_m * f)), gy = static_cast<float>(1.0 / (2 * impl_->meta.spacing_y_m * f));
    for (const lod::IRect& r : dirty) {
      // The heights: the rect's rows whole (each run of rows between wraps in one copy).
      for (std::int64_t y = r.y0; y <= r.y1 && y < r.y0 + N;) {
        const std::int64_t ty = mod(y), h = std::min({r.y1 - y + 1, N - ty, r.y0 + N - y});
        glNamedBufferSubData(impl_->heights[l].get(), static_cast<GLintptr>(ty * N * 4), static_cast<GLsizeiptr>(h * N * 4),
                             lv.heights.data() + ty * N);
        y += h;
      }
      // The trails' tint of the rect's samples.
      for (std::int64_t y = r.y0; y <= r.y1 && y < r.y0 + N; ++y)
        for (std::int64_t x = r.x0; x <= r.x1 && x < r.x0 + N; ++x) {
          const auto k = static_cast<std::size_t>(mod(y) * N + mod(x));
          const float depth = std::clamp(-lv.relief[k] / 0.03f, 0.0f, 1.0f);
          const auto t = static_cast<std::uint8_t>(std::lround(lv.coverage[k] * depth));
          if ((t != 0) != (sh.tint_texels[k] != 0)) t != 0 ? ++sh.tinted : --sh.tinted;
          sh.tint_texels[k] = t;
        }
      upload_rect(sh.tint.get(), r, GL_RED, GL_UNSIGNED_BYTE, sh.tint_texels.data(), 1);
      // The gradients of the rect and the samples beside it (their differences reach into it).
      const lod::IRect g{r.x0 - 1, r.y0 - 1, std::min(r.x1 + 1, r.x0 - 1 + N - 1), std::min(r.y1 + 1, r.y0 - 1 + N - 1)};
      for (std::int64_t y = g.y0; y <= g.y1; ++y)
        for (std::int64_t x = g.x0; x <= g.x1; ++x) {
          const std::int64_t row = mod(y) * N, up = mod(y + 1) * N, down = mod(y - 1) * N;
          const auto k = static_cast<std::size_t>(row + mod(x));
          sh.gradient_texels[2 * k] = (lv.heights[static_cast<std::size_t>(row + mod(x + 1))] - lv.heights[static_cast<std::size_t>(row + mod(x - 1))]) * gx;
          sh.gradient_texels[2 * k + 1] = (lv.heights[static_cast<std::size_t>(up + mod(x))] - lv.heights[static_cast<std::size_t>(down + mod(x))]) * gy;
        }
      upload_rect(sh.gradient.get(), g, GL_RG, GL_FLOAT, sh.gradient_texels.data(), 2 * sizeof(float));
    }
  }
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
}

FrameStats TerrainRenderer::render(const lod::Clipmap& c, const Camera& cam) {
  const auto t0 = Clock::now();
  FrameStats st;
  impl_->begin_frame();
  const bool statistics = impl_->vertex_invocations.get() != 0;
  if (statistics) {
    glBeginQuery(GL_VERTEX_SHADER_INVOCATIONS, impl_->vertex_invocations.get());
    glBeginQuery(GL_FRAGMENT_SHADER_INVOCATIONS, impl_->fragment_invocations.get());
  }
  const GLuint p = impl_->terrain.get();
  glUseProgram(p);
  const tdb::WorldMeta& m = c.meta();
  impl_->set_shading_uniforms(p, m);
  const lod::CameraOrigin origin = lod::camera_origin(m, cam.x_m, cam.y_m);
  const Eigen::Matrix4f vp = view_projection(cam);
  // The track tiles drawn this frame (with a fade, in view, the nearest kMaxTrackTiles): the
  // clipmap gives way in the cells of their rectangles that they mesh.
  std::vector<const Impl::TrackTile*> tracks;
  for (const auto& [key, t] : impl_->track_tiles) {
    if (impl_->region) break;  // the equal-area frame: the clipmap alone, as the brute-force mesh has no tracks
    if (!(t.fade > 0) || t.buffers.indices == 0) continue;
    const float lo[3] = {static_cast<float>(t.rect[0] - cam.x_m), static_cast<float>(t.rect[1] - cam.y_m), static_cast<float>(m.sea_level_m - 500.0 - cam.z_m)};
    const float hi[3] = {static_cast<float>(t.rect[2] - cam.x_m), static_cast<float>(t.rect[3] - cam.y_m), impl_->max_height + 10.0f - static_cast<float>(cam.z_m)};
    if (box_visible(vp, lo, hi)) tracks.push_back(&t);
  }
  auto distance = [&](const Impl::TrackTile* t) {
    const double dx = std::max({t->rect[0] - cam.x_m, 0.0, cam.x_m - t->rect[2]}), dy = std::max({t->rect[1] - cam.y_m, 0.0, cam.y_m - t->rect[3]});
    return dx * dx + dy * dy;
  };
  std::sort(tracks.begin(), tracks.end(), [&](const auto* a, const auto* b) { return distance(a) < distance(b); });
  if (tracks.size() > kMaxTrackTiles) tracks.resize(kMaxTrackTiles);
  std::vector<float> rects, cells;  // camera-relative x0, y0, x1, y1; fade and cell size
  {
    std::vector<GLuint> masks;
    for (const auto* t : tracks) {
      for (double v : {t->rect[0] - cam.x_m, t->rect[1] - cam.y_m, t->rect[2] - cam.x_m, t->rect[3] - cam.y_m}) rects.push_back(static_cast<float>(v));
      for (double v : {double{t->fade}, t->cell_m[0], t->cell_m[1], 0.0}) cells.push_back(static_cast<float>(v));
      masks.insert(masks.end(), t->mask.begin(), t->mask.end());
    }
    if (!tracks.empty()) {
      const auto count = static_cast<GLsizei>(tracks.size());
      glProgramUniform4fv(p, glGetUniformLocation(p, "u_track_rects"), count, rects.data());
      glProgramUniform4fv(p, glGetUniformLocation(p, "u_track_cells"), count, cells.data());
      glProgramUniform1uiv(p, glGetUniformLocation(p, "u_track_mask"), static_cast<GLsizei>(masks.size()), masks.data());
    }
  }
  // Finest level first: near to far, so that the depth test can reject hidden fragments before
  // they are shaded on hardware that tests early despite the shader's discard.
  const auto& reg = impl_->region;
  float region_rel[4] = {0, 0, 0, 0};
  if (reg)
    for (int k = 0; k < 4; ++k) region_rel[k] = static_cast<float>((*reg)[static_cast<std::size_t>(k)] - (k % 2 == 0 ? cam.x_m : cam.y_m));
  glProgramUniform1i(p, glGetUniformLocation(p, "u_region_on"), reg ? 1 : 0);
  glProgramUniform4f(p, glGetUniformLocation(p, "u_region"), region_rel[0], region_rel[1], region_rel[2], region_rel[3]);
  for (std::uint32_t l = 0; l < c.levels(); ++l) {
    if (!c.level(l).active) continue;
    std::optional<lod::IRect> hole;
    if (l > 0 && c.level(l - 1).active) hole = lod::hole_of(c.level(l - 1), c.level(l), c.n());
    MeshBuffers& mesh = impl_->mesh_for(hole);
    impl_->set_level_uniforms(p, c, l, cam);
    glBindVertexArray(mesh.vao.get());
    // Only the blocks in the view frustum (tested on the CPU: first between the world's lowest
    // and highest ground, then, if that passes, between the heights the block's vertices take;
    // 11-18 % of the triangles the first test kept are out of view), in two draws: the blocks
    // under a track tile's rectangle test each fragment against the tiles' masks, the others do
    // not (on llvmpipe that loop costs a fifth of a frame's shading).
    const lod::ClipLevel& lv = c.level(l);
    std::vector<GLsizei> counts[2];
    std::vector<const void*> offsets[2];
    const GLint track_count = glGetUniformLocation(p, "u_track_count");
    const float zlo = static_cast<float>(m.sea_level_m - 500.0 - cam.z_m), zhi = impl_->max_height + 10.0f - static_cast<float>(cam.z_m);
    for (const auto& b : mesh.blocks) {
      if (b.count == 0) continue;
      const auto [x0, y0] = lod::relative_xy(m, origin, (2 * (lv.origin_i + b.cells.x0)) << l, (2 * (lv.origin_j + b.cells.y0)) << l);
      const auto [x1, y1] = lod::relative_xy(m, origin, (2 * (lv.origin_i + b.cells.x1)) << l, (2 * (lv.origin_j + b.cells.y1)) << l);
      const float lo[3] = {x0, y0, zlo}, hi[3] = {x1, y1, zhi};
      if (!box_visible(vp, lo, hi)) continue;
      if (reg && (x1 < region_rel[0] || x0 > region_rel[2] || y1 < region_rel[1] || y0 > region_rel[3])) continue;
      // Blocks of up to 64 x 64 cells (n <= 511): a larger one's scan would cost more than its
      // triangles.
      if (b.cells.x1 - b.cells.x0 <= 64 && b.cells.y1 - b.cells.y0 <= 64) {
        if (auto [zmin, zmax] = c.height_range(l, b.cells); std::isfinite(zmin)) {
          if (!impl_->seabed) {  // the vertex shader lifts ground under the sea to its surface
            const auto sea = static_cast<float>(m.sea_level_m);
            zmin = std::max(zmin, sea), zmax = std::max(zmax, sea);
          }
          const float tight_lo[3] = {x0, y0, static_cast<float>(static_cast<double>(zmin) - cam.z_m)};
          const float tight_hi[3] = {x1, y1, static_cast<float>(static_cast<double>(zmax) - cam.z_m)};
          if (!box_visible(vp, tight_lo, tight_hi)) continue;
        }
      }
      // Over a cell a track tile meshes, or near enough for this level's tint (bilinear, blended
      // with the parent's: two of the parent's samples) to reach into one's neighbours, where
      // the mask loop fades it as the mesh fades in.
      bool under = false;
      const double pad = 4.0 * std::ldexp(std::max(m.spacing_x_m, m.spacing_y_m), static_cast<int>(l));
      for (std::size_t i = 0; i < tracks.size() && !under; ++i)
        under = tracks[i]->meshes_any(double{x0} + cam.x_m - pad, double{y0} + cam.y_m - pad, double{x1} + cam.x_m + pad, double{y1} + cam.y_m + pad);
      counts[under].push_back(static_cast<GLsizei>(b.count));
      offsets[under].push_back(reinterpret_cast<const void*>(static_cast<std::uintptr_t>(b.first) * sizeof(std::uint32_t)));
      st.triangles += b.count / 3;
    }
    for (int under = 0; under < 2; ++under) {
      if (counts[under].empty()) continue;
      glProgramUniform1i(p, track_count, under ? static_cast<GLint>(tracks.size()) : 0);
      glMultiDrawElements(GL_TRIANGLES, counts[under].data(), GL_UNSIGNED_INT, offsets[under].data(), static_cast<GLsizei>(counts[under].size()));
      ++st.draws;
    }
  }
  // The track tiles' meshes, each drawing the pixels its cells' clipmap left.
  if (!impl_->region) {  // an equal-area frame leaves the last frame's figures
    impl_->track_stats.tiles_drawn = 0;
    impl_->track_stats.triangles_drawn = 0;
  }
  if (!tracks.empty()) {
    const GLuint tp = impl_->track_program.get();
    glUseProgram(tp);
    impl_->set_shading_uniforms(tp, m);
    glProgramUniformMatrix4fv(tp, glGetUniformLocation(tp, "u_view_proj"), 1, GL_FALSE, vp.data());
    glProgramUniform1f(tp, glGetUniformLocation(tp, "u_cam_z"), static_cast<float>(cam.z_m));
    glProgramUniform1i(tp, glGetUniformLocation(tp, "u_mesh"), 2);
    glProgramUniform1i(tp, glGetUniformLocation(tp, "u_track_count"), 0);
    glProgramUniform2f(tp, glGetUniformLocation(tp, "u_cam_mod"), static_cast<float>(std::fmod(cam.x_m, 4096.0)), static_cast<float>(std::fmod(cam.y_m, 4096.0)));
    glDisable(GL_CULL_FACE);  // the skirts hang down on every side
    const bool tread = impl_->tread.get() != 0;
    if (tread) {
      glBindTextureUnit(6, impl_->tread.get());
      glProgramUniform1i(tp, glGetUniformLocation(tp, "u_tread"), 6);
      glProgramUniform3f(tp, glGetUniformLocation(tp, "u_tread_texel"), 1.0f / static_cast<float>(impl_->tread_across),
                         1.0f / static_cast<float>(impl_->tread_along), impl_->tread_period_m);
    }
    const GLint tread_on = glGetUniformLocation(tp, "u_tread_on");
    for (const auto* t : tracks) {
      glProgramUniform1i(tp, tread_on, tread && t->tread_normals ? 1 : 0);
      glProgramUniform3f(tp, glGetUniformLocation(tp, "u_origin_rel"), static_cast<float>(t->origin[0] - cam.x_m), static_cast<float>(t->origin[1] - cam.y_m),
                         static_cast<float>(t->origin[2] - cam.z_m));
      glProgramUniform1f(tp, glGetUniformLocation(tp, "u_track_self"), t->fade);
      glBindVertexArray(t->buffers.vao.get());
      // Only the tile's blocks in view.
      std::vector<GLsizei> counts;
      std::vector<const void*> offsets;
      for (const auto& b : t->blocks) {
        float lo[3], hi[3];
        for (std::size_t k = 0; k < 3; ++k) {
          const double o = t->origin[k] - (k == 0 ? cam.x_m : k == 1 ? cam.y_m : cam.z_m);
          lo[k] = static_cast<float>(static_cast<double>(b.lo[k]) + o), hi[k] = static_cast<float>(static_cast<double>(b.hi[k]) + o);
        }
        if (!box_visible(vp, lo, hi)) continue;
        counts.push_back(static_cast<GLsizei>(b.count));
        offsets.push_back(reinterpret_cast<const void*>(static_cast<std::uintptr_t>(b.first) * sizeof(std::uint32_t)));
        impl_->track_stats.triangles_drawn += b.count / 3;
      }
      if (counts.empty()) continue;
      glMultiDrawElements(GL_TRIANGLES, counts.data(), GL_UNSIGNED_INT, offsets.data(), static_cast<GLsizei>(counts.size()));
      ++st.draws;
      ++impl_->track_stats.tiles_drawn;
    }
    glEnable(GL_CULL_FACE);
    st.triangles += impl_->track_stats.triangles_drawn;
  }
  if (statistics) {
    glEndQuery(GL_VERTEX_SHADER_INVOCATIONS);
    glEndQuery(GL_FRAGMENT_SHADER_INVOCATIONS);
  }
  glFinish();
  st.render_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  if (statistics) {  // after glFinish: the results are there, no wait
    GLuint64 v = 0;
    glGetQueryObjectui64v(impl_->vertex_invocations.get(), GL_QUERY_RESULT, &v);
    st.vertex_invocations = v;
    glGetQueryObjectui64v(impl_->fragment_invocations.get(), GL_QUERY_RESULT, &v);
    st.fragment_invocations = v;
  }
  return st;
}

Image TerrainRenderer::read_pixels() const {
  Image img;
  img.width = impl_->width;
  img.height = impl_->height;
  std::vector<std::uint8_t> rgba(std::size_t{img.width} * img.height * 4);
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo.get());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, static_cast<GLsizei>(img.width), static_cast<GLsizei>(img.height), GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
  img.rgb.resize(std::size_t{img.width} * img.height * 3);
  for (std::uint32_t y = 0; y < img.height; ++y)  // GL's rows run bottom to top
    for (std::uint32_t x = 0; x < img.width; ++x)
      for (int ch = 0; ch < 3; ++ch)
        img.rgb[(std::size_t{y} * img.width + x) * 3 + static_cast<std::size_t>(ch)] =
            rgba[(std::size_t{img.height - 1 - y} * img.width + x) * 4 + static_cast<std::size_t>(ch)];
  return img;
}

std::vector<float> TerrainRenderer::capture_level_positions(const lod::Clipmap& c, const Camera& cam, std::uint32_t level,
                                                            std::vector<std::int32_t>* half_units) {
  std::optional<lod::IRect> hole;
  if (level > 0 && c.level(level - 1).valid) hole = lod::hole_of(c.level(level - 1), c.level(level), c.n());
  MeshBuffers& mesh = impl_->mesh_for(hole);
  const GLuint p = impl_->capture.get();
  glUseProgram(p);
  impl_->set_level_uniforms(p, c, level, cam);
  gl::Buffer out = gl::make_buffer();
  const auto bytes = static_cast<GLsizeiptr>(std::size_t(mesh.vertices) * 3 * sizeof(float));
  glNamedBufferStorage(out.get(), bytes, nullptr, GL_MAP_READ_BIT);
  glBindBufferBase(GL_TRANSFORM_FEEDBACK_BUFFER, 0, out.get());
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo.get());  // a surfaceless context has no default framebuffer
  glEnable(GL_RASTERIZER_DISCARD);
  glBindVertexArray(mesh.vao.get());
  glBeginTransformFeedback(GL_POINTS);
  glDrawArrays(GL_POINTS, 0, mesh.vertices);
  glEndTransformFeedback();
  glDisable(GL_RASTERIZER_DISCARD);
  std::vector<float> result(std::size_t(mesh.vertices) * 3);
  glGetNamedBufferSubData(out.get(), 0, bytes, result.data());
  if (half_units) {
    half_units->resize(std::size_t(mesh.vertices) * 2);
    glGetNamedBufferSubData(mesh.vbo.get(), 0, static_cast<GLsizeiptr>(half_units->size() * sizeof(std::int32_t)), half_units->data());
  }
  return result;
}

FrameStats TerrainRenderer::render_dust(std::span<const float> points, double voxel_m, const Camera& cam) {
  FrameStats st;
  if (points.size() < 4) return st;
  const auto t0 = Clock::now();
  MeshBuffers& b = impl_->dust;
  b.vao = gl::make_vertex_array();
  b.vbo = gl::make_buffer();
  glNamedBufferStorage(b.vbo.get(), static_cast<GLsizeiptr>(points.size() * sizeof(float)), points.data(), 0);
  glVertexArrayVertexBuffer(b.vao.get(), 0, b.vbo.get(), 0, 4 * sizeof(float));
  glEnableVertexArrayAttrib(b.vao.get(), 0);
  glVertexArrayAttribFormat(b.vao.get(), 0, 4, GL_FLOAT, GL_FALSE, 0);
  glVertexArrayAttribBinding(b.vao.get(), 0, 0);
  st.upload_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const auto t1 = Clock::now();
  // Over the terrain already drawn: its depth hides the dust behind hills; the dust writes none.
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo.get());
  glViewport(0, 0, static_cast<GLsizei>(impl_->width), static_cast<GLsizei>(impl_->height));
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_GREATER);
  glDepthMask(GL_FALSE);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glEnable(GL_PROGRAM_POINT_SIZE);
  const GLuint p = impl_->dust_program.get();
  glUseProgram(p);
  glProgramUniformMatrix4fv(p, glGetUniformLocation(p, "u_view_proj"), 1, GL_FALSE, view_projection(cam).data());
  glProgramUniform1f(p, glGetUniformLocation(p, "u_voxel_m"), static_cast<float>(voxel_m));
  glProgramUniform1f(p, glGetUniformLocation(p, "u_px_per_m"), static_cast<float>(cam.focal_px()));
  glBindVertexArray(b.vao.get());
  glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(points.size() / 4));
  glDisable(GL_BLEND);
  glDepthMask(GL_TRUE);
  glFinish();
  st.draws = 1;
  st.render_ms = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  return st;
}

FrameStats TerrainRenderer::render_mesh(const std::vector<float>& positions, const std::vector<std::uint32_t>& indices,
                                        const Camera& cam) {
  const auto t0 = Clock::now();
  FrameStats st;
  MeshBuffers& b = impl_->brute;
  b.vao = gl::make_vertex_array();
  b.vbo = gl::make_buffer();
  b.ibo = gl::make_buffer();
  glNamedBufferStorage(b.vbo.get(), static_cast<GLsizeiptr>(positions.size() * sizeof(float)), positions.data(), 0);
  glNamedBufferStorage(b.ibo.get(), static_cast<GLsizeiptr>(indices.size() * sizeof(std::uint32_t)), indices.data(), 0);
  glVertexArrayVertexBuffer(b.vao.get(), 0, b.vbo.get(), 0, 6 * sizeof(float));
  glVertexArrayElementBuffer(b.vao.get(), b.ibo.get());
  for (GLuint a = 0; a < 2; ++a) {
    glEnableVertexArrayAttrib(b.vao.get(), a);
    glVertexArrayAttribFormat(b.vao.get(), a, 3, GL_FLOAT, GL_FALSE, a * 3 * sizeof(float));
    glVertexArrayAttribBinding(b.vao.get(), a, 0);
  }
  st.upload_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  const auto t1 = Clock::now();
  impl_->begin_frame();
  const GLuint p = impl_->mesh_program.get();
  glUseProgram(p);
  glProgramUniformMatrix4fv(p, glGetUniformLocation(p, "u_view_proj"), 1, GL_FALSE, view_projection(cam).data());
  glProgramUniform1f(p, glGetUniformLocation(p, "u_cam_z"), static_cast<float>(cam.z_m));
  impl_->set_shading_uniforms(p, impl_->meta);
  glProgramUniform1i(p, glGetUniformLocation(p, "u_mesh"), 1);
  glProgramUniform2f(p, glGetUniformLocation(p, "u_cam_mod"), static_cast<float>(std::fmod(cam.x_m, 4096.0)),
                     static_cast<float>(std::fmod(cam.y_m, 4096.0)));
  glProgramUniform1f(p, glGetUniformLocation(p, "u_sea_level_rel"), static_cast<float>(impl_->meta.sea_level_m - cam.z_m));
  glBindVertexArray(b.vao.get());
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(indices.size()), GL_UNSIGNED_INT, nullptr);
  glFinish();
  st.triangles = indices.size() / 3;
  st.draws = 1;
  st.render_ms = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  return st;
}

}  // namespace furrow::render
