#include "furrow/render/mesh_view.h"

#include <Eigen/Dense>

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "gl.h"

namespace furrow::render {
namespace {

constexpr const char* kMeshViewVertex = R"(#version 450 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in float a_label;
uniform mat4 u_mvp;
uniform float u_z;
out vec3 v_pos;
flat out float v_label;
void main() {
  vec3 p = vec3(a_position.xy, a_position.z * u_z);
  v_pos = p;
  v_label = a_label;
  gl_Position = u_mvp * vec4(p, 1.0);
}
)";

constexpr const char* kMeshViewFragment = R"(#version 450 core
in vec3 v_pos;
flat in float v_label;
uniform int u_lines;
out vec4 color;
void main() {
  if (u_lines == 1) { color = v_label > 0.5 ? vec4(0.22, 0.1, 0.03, 1.0) : vec4(0.1, 0.12, 0.1, 1.0); return; }
  vec3 n = normalize(cross(dFdx(v_pos), dFdy(v_pos)));
  if (n.z < 0.0) n = -n;
  vec3 light = normalize(vec3(-0.4, -0.5, 0.75));
  float lambert = 0.35 + 0.65 * max(dot(n, light), 0.0);
  vec3 base = v_label > 0.5 ? vec3(0.80, 0.55, 0.32) : vec3(0.62, 0.70, 0.55);
  color = vec4(base * lambert, 1.0);
}
)";

}  // namespace

Result<Image> render_mesh_view(std::span<const float> xyz, std::span<const std::uint32_t> tris, std::span<const std::uint8_t> labels,
                               const MeshView& v) {
  if (xyz.size() % 3 != 0 || tris.size() % 3 != 0) return make_error(ErrorCode::kInvalidArgument, "mesh arrays must hold triples");
  if (!labels.empty() && labels.size() != tris.size() / 3) return make_error(ErrorCode::kInvalidArgument, "one label per triangle");
  if (v.width == 0 || v.height == 0 || v.width > 8192 || v.height > 8192) return make_error(ErrorCode::kInvalidArgument, "picture size must be 1..8192");
  auto vs = gl::compile(GL_VERTEX_SHADER, kMeshViewVertex, "mesh view vertex");
  if (!vs) return std::move(vs).error();
  auto fs = gl::compile(GL_FRAGMENT_SHADER, kMeshViewFragment, "mesh view fragment");
  if (!fs) return std::move(fs).error();
  auto prog = gl::link({&*vs, &*fs});
  if (!prog) return std::move(prog).error();
  // Flat per-triangle labels: unshared vertices (a picture, not a renderer).
  std::vector<float> verts;
  verts.reserve(tris.size() * 4);
  for (std::size_t t = 0; t < tris.size() / 3; ++t)
    for (std::size_t k = 0; k < 3; ++k) {
      const std::uint32_t i = tris[3 * t + k];
      if (static_cast<std::size_t>(i) * 3 + 2 >= xyz.size()) return make_error(ErrorCode::kInvalidArgument, "triangle refers to a missing vertex");
      verts.insert(verts.end(), {xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2], labels.empty() ? 0.0f : static_cast<float>(labels[t])});
    }
  gl::Buffer vbo = gl::make_buffer();
  glNamedBufferData(vbo.get(), static_cast<GLsizeiptr>(verts.size() * sizeof(float)), verts.data(), GL_STATIC_DRAW);
  gl::VertexArray vao = gl::make_vertex_array();
  glVertexArrayVertexBuffer(vao.get(), 0, vbo.get(), 0, 4 * sizeof(float));
  glEnableVertexArrayAttrib(vao.get(), 0);
  glVertexArrayAttribFormat(vao.get(), 0, 3, GL_FLOAT, GL_FALSE, 0);
  glVertexArrayAttribBinding(vao.get(), 0, 0);
  glEnableVertexArrayAttrib(vao.get(), 1);
  glVertexArrayAttribFormat(vao.get(), 1, 1, GL_FLOAT, GL_FALSE, 3 * sizeof(float));
  glVertexArrayAttribBinding(vao.get(), 1, 0);
  // Multisampled target, resolved into a plain one for reading.
  gl::Renderbuffer color = gl::make_renderbuffer(), depth = gl::make_renderbuffer(), resolved = gl::make_renderbuffer();
  glNamedRenderbufferStorageMultisample(color.get(), 4, GL_RGBA8, static_cast<GLsizei>(v.width), static_cast<GLsizei>(v.height));
  glNamedRenderbufferStorageMultisample(depth.get(), 4, GL_DEPTH_COMPONENT32F, static_cast<GLsizei>(v.width), static_cast<GLsizei>(v.height));
  glNamedRenderbufferStorage(resolved.get(), GL_RGBA8, static_cast<GLsizei>(v.width), static_cast<GLsizei>(v.height));
  gl::Framebuffer fbo = gl::make_framebuffer(), out = gl::make_framebuffer();
  glNamedFramebufferRenderbuffer(fbo.get(), GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color.get());
  glNamedFramebufferRenderbuffer(fbo.get(), GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth.get());
  glNamedFramebufferRenderbuffer(out.get(), GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, resolved.get());
  // Camera.
  const double yaw = v.yaw_deg * std::numbers::pi / 180, pitch = v.pitch_deg * std::numbers::pi / 180;
  const Eigen::Vector3d focus(v.focus_x, v.focus_y, v.focus_z * v.z_exaggeration);
  const Eigen::Vector3d eye = focus + v.distance_m * Eigen::Vector3d(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw), std::sin(pitch));
  const Eigen::Vector3d f = (focus - eye).normalized(), s = f.cross(Eigen::Vector3d::UnitZ()).normalized(), u = s.cross(f);
  Eigen::Matrix4d view = Eigen::Matrix4d::Identity();
  view.block<1, 3>(0, 0) = s.transpose();
  view.block<1, 3>(1, 0) = u.transpose();
  view.block<1, 3>(2, 0) = -f.transpose();
  view.block<3, 1>(0, 3) = -view.block<3, 3>(0, 0) * eye;
  const double n = v.distance_m * 0.01, fa = v.distance_m * 20, g = 1.0 / std::tan(v.fov_y_deg * std::numbers::pi / 360);
  const double aspect = static_cast<double>(v.width) / v.height;
  Eigen::Matrix4d proj = Eigen::Matrix4d::Zero();
  proj(0, 0) = g / aspect;
  proj(1, 1) = g;
  proj(2, 2) = (fa + n) / (n - fa);
  proj(2, 3) = 2 * fa * n / (n - fa);
  proj(3, 2) = -1;
  const Eigen::Matrix4f mvp = (proj * view).cast<float>();
  glBindFramebuffer(GL_FRAMEBUFFER, fbo.get());
  glViewport(0, 0, static_cast<GLsizei>(v.width), static_cast<GLsizei>(v.height));
  glClearColor(0.93f, 0.95f, 0.98f, 1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glUseProgram(prog->get());
  glUniformMatrix4fv(glGetUniformLocation(prog->get(), "u_mvp"), 1, GL_FALSE, mvp.data());
  glUniform1f(glGetUniformLocation(prog->get(), "u_z"), static_cast<float>(v.z_exaggeration));
  glBindVertexArray(vao.get());
  const auto count = static_cast<GLsizei>(verts.size() / 4);
  glEnable(GL_POLYGON_OFFSET_FILL);
  glPolygonOffset(1.0f, 1.0f);
  glUniform1i(glGetUniformLocation(prog->get(), "u_lines"), 0);
  glDrawArrays(GL_TRIANGLES, 0, count);
  glDisable(GL_POLYGON_OFFSET_FILL);
  if (v.wireframe) {
    glPolygonMode(GL_FRONT_AND_BACK, GL_LINE);
    glUniform1i(glGetUniformLocation(prog->get(), "u_lines"), 1);
    glDrawArrays(GL_TRIANGLES, 0, count);
    glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
  }
  glBlitNamedFramebuffer(fbo.get(), out.get(), 0, 0, static_cast<GLint>(v.width), static_cast<GLint>(v.height), 0, 0,
                         static_cast<GLint>(v.width), static_cast<GLint>(v.height), GL_COLOR_BUFFER_BIT, GL_NEAREST);
  glBindFramebuffer(GL_FRAMEBUFFER, out.get());
  std::vector<std::uint8_t> rgba(std::size_t{v.width} * v.height * 4);
  glReadPixels(0, 0, static_cast<GLsizei>(v.width), static_cast<GLsizei>(v.height), GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glBindVertexArray(0);
  if (const GLenum err = glGetError(); err != GL_NO_ERROR) return make_error(ErrorCode::kIo, "GL error " + std::to_string(err) + " drawing the mesh view");
  Image img;
  img.width = v.width;
  img.height = v.height;
  img.rgb.resize(std::size_t{v.width} * v.height * 3);
  for (std::uint32_t y = 0; y < v.height; ++y)
    for (std::uint32_t x = 0; x < v.width; ++x)
      for (int c = 0; c < 3; ++c)
        img.rgb[(std::size_t{y} * v.width + x) * 3 + static_cast<std::size_t>(c)] =
            rgba[(std::size_t{v.height - 1 - y} * v.width + x) * 4 + static_cast<std::size_t>(c)];
  return img;
}

}  // namespace furrow::render
