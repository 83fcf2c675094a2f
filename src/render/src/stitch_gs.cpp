#include "furrow/render/stitch_gs.h"

#include <cstring>
#include <string>

#include "gl.h"

namespace furrow::render {

std::string shader_source(const std::string& name);

namespace {

constexpr const char* kStitchVertex = R"(#version 450 core
layout(location = 0) in vec3 a_position;
out vec3 v_world;
void main() { v_world = a_position; gl_Position = vec4(0.0); }
)";

// The shader with a define after its #version line.
std::string with_define(const std::string& src, const char* define) {
  const auto eol = src.find('\n');
  return src.substr(0, eol + 1) + "#define " + define + "\n" + src.substr(eol + 1);
}

}  // namespace

struct GsStitcher::Impl {
  gl::Program classify{0}, stitch{0};
  gl::VertexArray vao{0};
  gl::Framebuffer fbo{0};  // a surfaceless context has no default framebuffer, even for discarded draws
  gl::Renderbuffer color{0};
};

GsStitcher::GsStitcher() : impl_(std::make_unique<Impl>()) {}
GsStitcher::~GsStitcher() = default;

Result<std::unique_ptr<GsStitcher>> GsStitcher::create() {
  const std::string geom = shader_source("stitch.geom");
  if (geom.empty()) return make_error(ErrorCode::kNotFound, "shader stitch.geom is missing");
  auto vs = gl::compile(GL_VERTEX_SHADER, kStitchVertex, "stitch vertex");
  if (!vs) return std::move(vs).error();
  auto gs_classify = gl::compile(GL_GEOMETRY_SHADER, with_define(geom, "FURROW_CLASSIFY"), "stitch.geom (classify)");
  if (!gs_classify) return std::move(gs_classify).error();
  auto gs = gl::compile(GL_GEOMETRY_SHADER, geom, "stitch.geom");
  if (!gs) return std::move(gs).error();
  std::unique_ptr<GsStitcher> s(new GsStitcher());
  auto pc = gl::link({&*vs, &*gs_classify}, {"tf_position", "tf_case", "tf_source"});
  if (!pc) return std::move(pc).error();
  auto ps = gl::link({&*vs, &*gs}, {"tf_position", "tf_case", "tf_source"});
  if (!ps) return std::move(ps).error();
  s->impl_->classify = std::move(*pc);
  s->impl_->stitch = std::move(*ps);
  s->impl_->vao = gl::make_vertex_array();
  s->impl_->color = gl::make_renderbuffer();
  glNamedRenderbufferStorage(s->impl_->color.get(), GL_RGBA8, 1, 1);
  s->impl_->fbo = gl::make_framebuffer();
  glNamedFramebufferRenderbuffer(s->impl_->fbo.get(), GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, s->impl_->color.get());
  return s;
}

Result<GsCut> GsStitcher::cut(std::span<const float> xyz, const std::array<float, 8>& quad) {
  if (xyz.size() % 9 != 0) return make_error(ErrorCode::kInvalidArgument, "triangles must be 9 floats each");
  const auto n = static_cast<GLsizei>(xyz.size() / 9);
  GsCut out;
  if (n == 0) return out;
  gl::Buffer vbo = gl::make_buffer();
  glNamedBufferData(vbo.get(), static_cast<GLsizeiptr>(xyz.size() * sizeof(float)), xyz.data(), GL_STATIC_DRAW);
  const GLuint vao = impl_->vao.get();
  glVertexArrayVertexBuffer(vao, 0, vbo.get(), 0, 3 * sizeof(float));
  glEnableVertexArrayAttrib(vao, 0);
  glVertexArrayAttribFormat(vao, 0, 3, GL_FLOAT, GL_FALSE, 0);
  glVertexArrayAttribBinding(vao, 0, 0);
  glBindVertexArray(vao);
  glBindFramebuffer(GL_FRAMEBUFFER, impl_->fbo.get());
  glEnable(GL_RASTERIZER_DISCARD);
  // One record: vec3 position, int case, int source = 5 x 4 bytes.
  constexpr std::size_t kRecord = 5;
  auto run = [&](const gl::Program& prog, GLenum mode, std::size_t max_records, std::vector<float>& records) -> GLuint {
    glUseProgram(prog.get());
    glUniform2fv(glGetUniformLocation(prog.get(), "u_quad"), 4, quad.data());
    gl::Buffer tf = gl::make_buffer();
    glNamedBufferData(tf.get(), static_cast<GLsizeiptr>(max_records * kRecord * sizeof(float)), nullptr, GL_STREAM_READ);
    glBindBufferBase(GL_TRANSFORM_FEEDBACK_BUFFER, 0, tf.get());
    gl::Query q = gl::make_query(GL_TRANSFORM_FEEDBACK_PRIMITIVES_WRITTEN);
    glBeginQuery(GL_TRANSFORM_FEEDBACK_PRIMITIVES_WRITTEN, q.get());
    glBeginTransformFeedback(mode);
    glDrawArrays(GL_TRIANGLES, 0, n * 3);
    glEndTransformFeedback();
    glEndQuery(GL_TRANSFORM_FEEDBACK_PRIMITIVES_WRITTEN);
    GLuint prims = 0;
    glGetQueryObjectuiv(q.get(), GL_QUERY_RESULT, &prims);
    const std::size_t per = mode == GL_POINTS ? 1 : 3;
    records = std::vector<float>(static_cast<std::size_t>(prims) * per * kRecord, 0.0f);
    if (!records.empty())
      glGetNamedBufferSubData(tf.get(), 0, static_cast<GLsizeiptr>(records.size() * sizeof(float)), records.data());
    glBindBufferBase(GL_TRANSFORM_FEEDBACK_BUFFER, 0, 0);
    return prims;
  };
  std::vector<float> rec;
  run(impl_->classify, GL_POINTS, static_cast<std::size_t>(n), rec);
  out.case_code.assign(static_cast<std::size_t>(n), -1);
  for (std::size_t r = 0; r + kRecord <= rec.size(); r += kRecord) {
    int code = 0, src = 0;
    std::memcpy(&code, &rec[r + 3], sizeof code);
    std::memcpy(&src, &rec[r + 4], sizeof src);
    if (src >= 0 && src < n) out.case_code[static_cast<std::size_t>(src)] = code;
  }
  // At most 16 triangles per input triangle (max_vertices = 48).
  const GLuint prims = run(impl_->stitch, GL_TRIANGLES, static_cast<std::size_t>(n) * 48, rec);
  out.remainder_xyz.reserve(static_cast<std::size_t>(prims) * 9);
  for (std::size_t r = 0; r + kRecord <= rec.size(); r += kRecord) {
    out.remainder_xyz.insert(out.remainder_xyz.end(), rec.begin() + static_cast<std::ptrdiff_t>(r),
                             rec.begin() + static_cast<std::ptrdiff_t>(r + 3));
    if ((r / kRecord) % 3 == 0) {
      int src = 0;
      std::memcpy(&src, &rec[r + 4], sizeof src);
      out.remainder_source.push_back(src);
    }
  }
  glDisable(GL_RASTERIZER_DISCARD);
  glBindVertexArray(0);
  const GLenum err = glGetError();
  if (err != GL_NO_ERROR) return make_error(ErrorCode::kIo, "GL error " + std::to_string(err) + " in the geometry-shader stitcher");
  return out;
}

}  // namespace furrow::render
