#include "furrow/render/context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace furrow::render {

struct GlContext::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::string renderer, platform;
  bool software = true;
  ~Impl() {
    if (display != EGL_NO_DISPLAY) {
      eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      if (context != EGL_NO_CONTEXT) eglDestroyContext(display, context);
      eglTerminate(display);
    }
  }
};

namespace {

template <typename F>
F proc(const char* name) {
  return reinterpret_cast<F>(eglGetProcAddress(name));
}

bool has_extension(const char* list, const char* name) {
  if (!list) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n)
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

// A hardware device if EGL_EXT_device_enumeration finds one, else no display.
EGLDisplay hardware_display() {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!has_extension(client, "EGL_EXT_device_enumeration") && !has_extension(client, "EGL_EXT_device_base"))
    return EGL_NO_DISPLAY;
  auto query_devices = proc<PFNEGLQUERYDEVICESEXTPROC>("eglQueryDevicesEXT");
  auto query_string = proc<PFNEGLQUERYDEVICESTRINGEXTPROC>("eglQueryDeviceStringEXT");
  auto platform_display = proc<PFNEGLGETPLATFORMDISPLAYEXTPROC>("eglGetPlatformDisplayEXT");
  if (!query_devices || !query_string || !platform_display) return EGL_NO_DISPLAY;
  EGLDeviceEXT devices[16];
  EGLint count = 0;
  if (!query_devices(16, devices, &count)) return EGL_NO_DISPLAY;
  for (EGLint k = 0; k < count; ++k) {
    const char* ext = query_string(devices[k], EGL_EXTENSIONS);
    if (has_extension(ext, "EGL_MESA_device_software")) continue;
    EGLDisplay d = platform_display(EGL_PLATFORM_DEVICE_EXT, devices[k], nullptr);
    if (d != EGL_NO_DISPLAY) return d;
  }
  return EGL_NO_DISPLAY;
}

Error egl_error(const std::string& what) {
  char code[32];
  std::snprintf(code, sizeof code, "0x%04x", static_cast<unsigned>(eglGetError()));
  return make_error(ErrorCode::kIo, "EGL: " + what + " failed (" + code + "); install libegl-mesa0 libgl1-mesa-dri");
}

}  // namespace

Result<GlContext> GlContext::create_headless() {
  // llvmpipe: one rasteriser thread per core is best here (PLATFORM.md); respect a user's choice.
  setenv("LP_NUM_THREADS", "2", 0);
  auto impl = std::make_unique<Impl>();
  impl->display = hardware_display();
  impl->platform = "device";
  if (impl->display == EGL_NO_DISPLAY) {
    auto platform_display = proc<PFNEGLGETPLATFORMDISPLAYEXTPROC>("eglGetPlatformDisplayEXT");
    if (!platform_display) return make_error(ErrorCode::kUnsupported, "EGL: eglGetPlatformDisplayEXT is missing");
    impl->display = platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    impl->platform = "surfaceless";
  }
  if (impl->display == EGL_NO_DISPLAY) return egl_error("getting a display");
  EGLint major = 0, minor = 0;
  if (!eglInitialize(impl->display, &major, &minor)) {
    impl->display = EGL_NO_DISPLAY;
    return egl_error("eglInitialize");
  }
  if (!eglBindAPI(EGL_OPENGL_API)) return egl_error("binding desktop OpenGL");
  const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint n = 0;
  const bool no_config = has_extension(eglQueryString(impl->display, EGL_EXTENSIONS), "EGL_KHR_no_config_context");
  if (!no_config && (!eglChooseConfig(impl->display, config_attribs, &config, 1, &n) || n < 1))
    return egl_error("choosing a config");
  const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5, EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  impl->context = eglCreateContext(impl->display, no_config ? EGL_NO_CONFIG_KHR : config, EGL_NO_CONTEXT, ctx_attribs);
  if (impl->context == EGL_NO_CONTEXT) return egl_error("creating an OpenGL 4.5 core context");
  if (!eglMakeCurrent(impl->display, EGL_NO_SURFACE, EGL_NO_SURFACE, impl->context)) return egl_error("eglMakeCurrent");
  const auto* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  impl->renderer = r ? r : "unknown";
  impl->software = impl->renderer.find("llvmpipe") != std::string::npos || impl->renderer.find("softpipe") != std::string::npos ||
                   impl->renderer.find("SwiftShader") != std::string::npos;
  return GlContext(std::move(impl));
}

GlContext::GlContext(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GlContext::GlContext(GlContext&&) noexcept = default;
GlContext& GlContext::operator=(GlContext&&) noexcept = default;
GlContext::~GlContext() = default;
const std::string& GlContext::renderer() const { return impl_->renderer; }
const std::string& GlContext::platform() const { return impl_->platform; }
bool GlContext::software() const { return impl_->software; }

}  // namespace furrow::render
