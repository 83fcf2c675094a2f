#pragma once
// A headless OpenGL 4.5 core context through EGL: the device platform when a hardware GPU
// is present (NVIDIA), else Mesa's surfaceless platform (llvmpipe). Move-only; the context is
// current on the thread that created it, which is the only thread that may use GL.

#include <memory>
#include <string>

#include "furrow/terrain_db/result.h"

namespace furrow::render {

class GlContext {
 public:
  static Result<GlContext> create_headless();
  GlContext(GlContext&&) noexcept;
  GlContext& operator=(GlContext&&) noexcept;
  ~GlContext();

  const std::string& renderer() const;  // GL_RENDERER
  const std::string& platform() const;  // "device" or "surfaceless"
  bool software() const;                // llvmpipe or another CPU rasteriser

 private:
  struct Impl;
  explicit GlContext(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace furrow::render
