#pragma once
// Move-only RAII handles for GL objects, and shader compilation with its log.

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <string>
#include <utility>

#include "furrow/terrain_db/result.h"

namespace furrow::render::gl {

template <void (*Delete)(GLuint)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(GLuint id) : id_(id) {}
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, 0)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) { reset(); id_ = std::exchange(o.id_, 0); }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  GLuint get() const { return id_; }
  void reset() { if (id_) Delete(id_); id_ = 0; }

 private:
  GLuint id_ = 0;
};

inline void delete_buffer(GLuint id) { glDeleteBuffers(1, &id); }
inline void delete_vertex_array(GLuint id) { glDeleteVertexArrays(1, &id); }
inline void delete_texture(GLuint id) { glDeleteTextures(1, &id); }
inline void delete_framebuffer(GLuint id) { glDeleteFramebuffers(1, &id); }
inline void delete_renderbuffer(GLuint id) { glDeleteRenderbuffers(1, &id); }
inline void delete_program(GLuint id) { glDeleteProgram(id); }
inline void delete_shader(GLuint id) { glDeleteShader(id); }
inline void delete_query(GLuint id) { glDeleteQueries(1, &id); }

using Buffer = Handle<delete_buffer>;
using VertexArray = Handle<delete_vertex_array>;
using Texture = Handle<delete_texture>;
using Framebuffer = Handle<delete_framebuffer>;
using Renderbuffer = Handle<delete_renderbuffer>;
using Program = Handle<delete_program>;
using Shader = Handle<delete_shader>;
using Query = Handle<delete_query>;

inline Buffer make_buffer() { GLuint id = 0; glCreateBuffers(1, &id); return Buffer(id); }
inline VertexArray make_vertex_array() { GLuint id = 0; glCreateVertexArrays(1, &id); return VertexArray(id); }
inline Texture make_texture(GLenum target) { GLuint id = 0; glCreateTextures(target, 1, &id); return Texture(id); }
inline Framebuffer make_framebuffer() { GLuint id = 0; glCreateFramebuffers(1, &id); return Framebuffer(id); }
inline Renderbuffer make_renderbuffer() { GLuint id = 0; glCreateRenderbuffers(1, &id); return Renderbuffer(id); }
inline Query make_query(GLenum target) { GLuint id = 0; glCreateQueries(target, 1, &id); return Query(id); }

inline Result<Shader> compile(GLenum stage, const std::string& source, const std::string& name) {
  Shader s(glCreateShader(stage));
  const char* src = source.c_str();
  glShaderSource(s.get(), 1, &src, nullptr);
  glCompileShader(s.get());
  GLint ok = 0;
  glGetShaderiv(s.get(), GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetShaderInfoLog(s.get(), sizeof log, nullptr, log);
    std::string l(log);
    for (char& c : l) if (c == '\n') c = ' ';
    return make_error(ErrorCode::kInvalidArgument, "shader " + name + " does not compile: " + l);
  }
  return s;
}

// Links a program; `varyings` (if any) are captured by transform feedback.
inline Result<Program> link(std::initializer_list<const Shader*> shaders, std::initializer_list<const char*> varyings = {}) {
  Program p(glCreateProgram());
  for (const Shader* s : shaders) glAttachShader(p.get(), s->get());
  if (varyings.size() > 0)
    glTransformFeedbackVaryings(p.get(), static_cast<GLsizei>(varyings.size()), varyings.begin(), GL_INTERLEAVED_ATTRIBS);
  glLinkProgram(p.get());
  GLint ok = 0;
  glGetProgramiv(p.get(), GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[2048] = {};
    glGetProgramInfoLog(p.get(), sizeof log, nullptr, log);
    std::string l(log);
    for (char& c : l) if (c == '\n') c = ' ';
    return make_error(ErrorCode::kInvalidArgument, "shader program does not link: " + l);
  }
  return p;
}

}  // namespace furrow::render::gl
