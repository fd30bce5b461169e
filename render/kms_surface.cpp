#include "render/kms_surface.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <fcntl.h>
#include <gbm.h>
#include <poll.h>
#include <time.h>
#include <unistd.h>
#include <xf86drm.h>
#include <xf86drmMode.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace render {
namespace {

int64_t monoNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

constexpr int kFbSlots = 4;  // GBM surfaces rotate through 2-3 buffers

}  // namespace

struct KmsSurface::Impl {
  int fd = -1;
  uint32_t connector_id = 0, crtc_id = 0;
  drmModeModeInfo mode{};
  drmModeCrtc* saved_crtc = nullptr;
  gbm_device* gbm = nullptr;
  gbm_surface* gsurf = nullptr;
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  EGLSurface esurf = EGL_NO_SURFACE;
  bool egl_initialised = false;
  struct Slot {
    gbm_bo* bo = nullptr;
    uint32_t fb = 0;
  } slots[kFbSlots];
  gbm_bo* front = nullptr;    // on screen
  gbm_bo* pending = nullptr;  // queued flip
  bool flip_pending = false;
  bool crtc_set = false;
  int64_t flip_wait_ns = 34'000'000;

  static void onFlip(int, unsigned, unsigned, unsigned, void* data) { static_cast<Impl*>(data)->flip_pending = false; }
  //! The framebuffer id for `bo`, adding it on first use.
  uint32_t fbFor(gbm_bo* bo) {
    for (Slot& s : slots) {
      if (s.bo == bo) return s.fb;
    }
    Slot* free_slot = nullptr;
    for (Slot& s : slots) {
      if (s.bo == nullptr || (s.bo != front && s.bo != pending)) {
        free_slot = &s;
        if (s.bo == nullptr) break;
      }
    }
    if (free_slot == nullptr) return 0;
    if (free_slot->fb) drmModeRmFB(fd, free_slot->fb);
    uint32_t handles[4] = {gbm_bo_get_handle(bo).u32, 0, 0, 0};
    uint32_t pitches[4] = {gbm_bo_get_stride(bo), 0, 0, 0};
    uint32_t offsets[4] = {0, 0, 0, 0};
    uint32_t fb = 0;
    if (drmModeAddFB2(fd, gbm_bo_get_width(bo), gbm_bo_get_height(bo), GBM_FORMAT_XRGB8888, handles, pitches, offsets,
                      &fb, 0) != 0) {
      free_slot->bo = nullptr;
      free_slot->fb = 0;
      return 0;
    }
    free_slot->bo = bo;
    free_slot->fb = fb;
    return fb;
  }
  //! Waits (bounded) for the pending flip's event. True when no flip is pending any more.
  bool waitFlip(int64_t budget_ns, int64_t* waited_ns) {
    const int64_t t0 = monoNs();
    drmEventContext ev{};
    ev.version = 2;
    ev.page_flip_handler = &Impl::onFlip;
    while (flip_pending) {
      const int64_t left = budget_ns - (monoNs() - t0);
      if (left <= 0) break;
      pollfd p{fd, POLLIN, 0};
      const int r = poll(&p, 1, static_cast<int>((left + 999'999) / 1'000'000));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) break;
      if (drmHandleEvent(fd, &ev) != 0) break;
    }
    *waited_ns += monoNs() - t0;
    return !flip_pending;
  }
};

KmsSurface::KmsSurface() : impl_(std::make_unique<Impl>()) {}
KmsSurface::~KmsSurface() { close(); }

fw::Status KmsSurface::open(const KmsConfig& cfg, fw::ErrorText* err) {
  close();
  counters_ = KmsCounters{};
  Impl& d = *impl_;
  const char* dev = cfg.device != nullptr ? cfg.device : "(null)";
  if (cfg.device == nullptr || cfg.flip_wait_ns <= 0 || cfg.flip_wait_ns > 1'000'000'000)
    return fail(err, fw::Status::InvalidArg, "KMS: device path and a flip wait of 1 ns..1 s are required");
  d.flip_wait_ns = cfg.flip_wait_ns;
  d.fd = ::open(cfg.device, O_RDWR | O_CLOEXEC);
  if (d.fd < 0) {
    const int e = errno;
    const fw::Status s = (e == ENOENT || e == ENODEV || e == ENXIO) ? fw::Status::Disconnected
                         : (e == EBUSY)                             ? fw::Status::Busy
                                                                    : fw::Status::IoError;
    return fail(err, s, "KMS: %s: cannot open the DRM device: %s%s", dev, std::strerror(e),
                e == EACCES ? " (is the user in the 'video' group?)" : "");
  }
  drmModeRes* res = drmModeGetResources(d.fd);
  if (res == nullptr) {
    const int e = errno;
    close();
    return fail(err, fw::Status::Unsupported, "KMS: %s is not a KMS display device (drmModeGetResources: %s)", dev,
                std::strerror(e));
  }
  // Connector: the first connected one with modes.
  drmModeConnector* conn = nullptr;
  for (int i = 0; i < res->count_connectors && conn == nullptr; ++i) {
    drmModeConnector* c = drmModeGetConnector(d.fd, res->connectors[i]);
    if (c != nullptr && c->connection == DRM_MODE_CONNECTED && c->count_modes > 0) conn = c;
    else if (c != nullptr) drmModeFreeConnector(c);
  }
  if (conn == nullptr) {
    drmModeFreeResources(res);
    close();
    return fail(err, fw::Status::Disconnected, "KMS: %s: no connected display (check the panel cable)", dev);
  }
  // Mode: the wanted size (and rate), else the preferred mode, else the first.
  int pick = -1, preferred = -1;
  for (int i = 0; i < conn->count_modes; ++i) {
    const drmModeModeInfo& m = conn->modes[i];
    if ((m.type & DRM_MODE_TYPE_PREFERRED) && preferred < 0) preferred = i;
    if (pick < 0 && cfg.width != 0 && m.hdisplay == cfg.width && m.vdisplay == cfg.height &&
        (cfg.refresh_hz == 0 || m.vrefresh == cfg.refresh_hz)) {
      pick = i;
    }
  }
  if (pick < 0) pick = preferred >= 0 ? preferred : 0;
  d.mode = conn->modes[pick];
  d.connector_id = conn->connector_id;
  // CRTC: the one the connector's encoder drives, else any the encoders allow.
  uint32_t crtc = 0;
  if (conn->encoder_id) {
    drmModeEncoder* enc = drmModeGetEncoder(d.fd, conn->encoder_id);
    if (enc != nullptr) {
      crtc = enc->crtc_id;
      drmModeFreeEncoder(enc);
    }
  }
  for (int i = 0; i < conn->count_encoders && crtc == 0; ++i) {
    drmModeEncoder* enc = drmModeGetEncoder(d.fd, conn->encoders[i]);
    if (enc == nullptr) continue;
    for (int k = 0; k < res->count_crtcs; ++k) {
      if (enc->possible_crtcs & (1u << k)) {
        crtc = res->crtcs[k];
        break;
      }
    }
    drmModeFreeEncoder(enc);
  }
  drmModeFreeConnector(conn);
  drmModeFreeResources(res);
  if (crtc == 0) {
    close();
    return fail(err, fw::Status::Unsupported, "KMS: %s: no CRTC can drive the connected display", dev);
  }
  d.crtc_id = crtc;
  d.saved_crtc = drmModeGetCrtc(d.fd, crtc);
  std::snprintf(mode_name_, sizeof mode_name_, "%ux%u@%u", d.mode.hdisplay, d.mode.vdisplay, d.mode.vrefresh);

  d.gbm = gbm_create_device(d.fd);
  if (d.gbm == nullptr) {
    close();
    return fail(err, fw::Status::Unsupported, "KMS: %s: gbm_create_device failed", dev);
  }
  d.gsurf = gbm_surface_create(d.gbm, d.mode.hdisplay, d.mode.vdisplay, GBM_FORMAT_XRGB8888,
                               GBM_BO_USE_SCANOUT | GBM_BO_USE_RENDERING);
  if (d.gsurf == nullptr) {
    close();
    return fail(err, fw::Status::Unsupported, "KMS: %s: cannot create a %s XRGB8888 scan-out surface", dev, mode_name_);
  }
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  auto create_window = reinterpret_cast<PFNEGLCREATEPLATFORMWINDOWSURFACEEXTPROC>(
      eglGetProcAddress("eglCreatePlatformWindowSurfaceEXT"));
  if (get_display == nullptr || create_window == nullptr) {
    close();
    return fail(err, fw::Status::Unsupported, "EGL: no EGL_EXT_platform_base entry points");
  }
  d.display = get_display(EGL_PLATFORM_GBM_KHR, d.gbm, nullptr);
  if (d.display == EGL_NO_DISPLAY || eglInitialize(d.display, nullptr, nullptr) != EGL_TRUE) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::Unsupported, "EGL: no GBM display on %s: %s", dev, eglErrorName(e));
  }
  d.egl_initialised = true;
  if (eglBindAPI(EGL_OPENGL_ES_API) != EGL_TRUE) {
    close();
    return fail(err, fw::Status::Unsupported, "EGL: eglBindAPI(OpenGL ES) failed");
  }
  const EGLint attribs[] = {EGL_SURFACE_TYPE,
                            EGL_WINDOW_BIT,
                            EGL_RENDERABLE_TYPE,
                            EGL_OPENGL_ES3_BIT,
                            EGL_RED_SIZE,
                            8,
                            EGL_GREEN_SIZE,
                            8,
                            EGL_BLUE_SIZE,
                            8,
                            EGL_DEPTH_SIZE,
                            24,
                            EGL_NONE};
  EGLConfig configs[32];
  EGLint n = 0;
  EGLConfig config = nullptr;
  if (eglChooseConfig(d.display, attribs, configs, 32, &n) == EGL_TRUE) {
    for (EGLint i = 0; i < n && config == nullptr; ++i) {
      EGLint visual = 0;
      if (eglGetConfigAttrib(d.display, configs[i], EGL_NATIVE_VISUAL_ID, &visual) && visual == GBM_FORMAT_XRGB8888)
        config = configs[i];
    }
  }
  if (config == nullptr) {
    close();
    return fail(err, fw::Status::Unsupported, "EGL: no XRGB8888 OpenGL ES 3 window config with a depth buffer");
  }
  const EGLint ctx_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0, EGL_NONE};
  d.context = eglCreateContext(d.display, config, EGL_NO_CONTEXT, ctx_attribs);
  if (d.context == EGL_NO_CONTEXT) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::Unsupported, "EGL: cannot create an OpenGL ES 3.0 context: %s", eglErrorName(e));
  }
  d.esurf = create_window(d.display, config, d.gsurf, nullptr);
  if (d.esurf == EGL_NO_SURFACE || eglMakeCurrent(d.display, d.esurf, d.esurf, d.context) != EGL_TRUE) {
    const EGLint e = eglGetError();
    close();
    return fail(err, fw::Status::Unsupported, "EGL: cannot create or bind the GBM window surface: %s", eglErrorName(e));
  }
  eglSwapInterval(d.display, 0);  // pacing is the page flip's job
  width_ = d.mode.hdisplay;
  height_ = d.mode.vdisplay;
  return fw::Status::Ok;
}

void KmsSurface::close() {
  Impl& d = *impl_;
  if (d.fd >= 0 && d.flip_pending) {
    int64_t waited = 0;
    d.waitFlip(100'000'000, &waited);  // bounded: let an outstanding flip land before freeing its buffer
  }
  if (d.fd >= 0 && d.saved_crtc != nullptr && d.crtc_set) {
    drmModeSetCrtc(d.fd, d.saved_crtc->crtc_id, d.saved_crtc->buffer_id, d.saved_crtc->x, d.saved_crtc->y,
                   &d.connector_id, 1, &d.saved_crtc->mode);
  }
  if (d.saved_crtc != nullptr) drmModeFreeCrtc(d.saved_crtc);
  d.saved_crtc = nullptr;
  for (Impl::Slot& s : d.slots) {
    if (s.fb) drmModeRmFB(d.fd, s.fb);
    s = Impl::Slot{};
  }
  if (d.gsurf != nullptr) {
    if (d.front != nullptr) gbm_surface_release_buffer(d.gsurf, d.front);
    if (d.pending != nullptr) gbm_surface_release_buffer(d.gsurf, d.pending);
  }
  d.front = d.pending = nullptr;
  if (d.display != EGL_NO_DISPLAY && d.egl_initialised) {
    eglMakeCurrent(d.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (d.esurf != EGL_NO_SURFACE) eglDestroySurface(d.display, d.esurf);
    if (d.context != EGL_NO_CONTEXT) eglDestroyContext(d.display, d.context);
    eglTerminate(d.display);
  }
  d.esurf = EGL_NO_SURFACE;
  d.context = EGL_NO_CONTEXT;
  d.display = EGL_NO_DISPLAY;
  d.egl_initialised = false;
  if (d.gsurf != nullptr) gbm_surface_destroy(d.gsurf);
  if (d.gbm != nullptr) gbm_device_destroy(d.gbm);
  d.gsurf = nullptr;
  d.gbm = nullptr;
  if (d.fd >= 0) ::close(d.fd);
  d.fd = -1;
  d.flip_pending = d.crtc_set = false;
  width_ = height_ = 0;
  mode_name_[0] = 0;
}

fw::Status KmsSurface::present(PresentStats* stats, fw::ErrorText* err) {
  Impl& d = *impl_;
  PresentStats st{};
  if (d.esurf == EGL_NO_SURFACE) return fail(err, fw::Status::NotReady, "KMS: surface not open");
  // The previous flip must have landed before its buffer can be released: bounded wait, else drop.
  if (d.flip_pending && !d.waitFlip(d.flip_wait_ns, &st.wait_ns)) {
    ++counters_.flip_timeouts;
    st.timed_out = true;
    if (stats) *stats = st;
    return fw::Status::Timeout;
  }
  if (d.pending != nullptr) {  // the flip landed: the old front buffer is free again
    if (d.front != nullptr) gbm_surface_release_buffer(d.gsurf, d.front);
    d.front = d.pending;
    d.pending = nullptr;
  }
  if (eglSwapBuffers(d.display, d.esurf) != EGL_TRUE) {
    ++counters_.flip_errors;
    return fail(err, fw::Status::IoError, "EGL: eglSwapBuffers failed: %s", eglErrorName(eglGetError()));
  }
  gbm_bo* bo = gbm_surface_lock_front_buffer(d.gsurf);
  const uint32_t fb = bo != nullptr ? d.fbFor(bo) : 0;
  if (fb == 0) {
    if (bo != nullptr) gbm_surface_release_buffer(d.gsurf, bo);
    ++counters_.flip_errors;
    return fail(err, fw::Status::IoError, "KMS: cannot add a framebuffer for the new frame: %s", std::strerror(errno));
  }
  if (!d.crtc_set) {
    if (drmModeSetCrtc(d.fd, d.crtc_id, fb, 0, 0, &d.connector_id, 1, &d.mode) != 0) {
      const int e = errno;
      gbm_surface_release_buffer(d.gsurf, bo);
      ++counters_.mode_set_errors;
      return fail(err, e == EACCES || e == EPERM ? fw::Status::Busy : fw::Status::IoError,
                  "KMS: drmModeSetCrtc failed: %s%s", std::strerror(e),
                  e == EACCES || e == EPERM ? " (another process is DRM master)" : "");
    }
    d.crtc_set = true;
    if (d.front != nullptr) gbm_surface_release_buffer(d.gsurf, d.front);
    d.front = bo;
    st.flipped = true;
    ++counters_.flips;
  } else {
    if (drmModePageFlip(d.fd, d.crtc_id, fb, DRM_MODE_PAGE_FLIP_EVENT, &d) != 0) {
      const int e = errno;
      gbm_surface_release_buffer(d.gsurf, bo);
      ++counters_.flip_errors;
      return fail(err, fw::Status::IoError, "KMS: drmModePageFlip failed: %s", std::strerror(e));
    }
    d.pending = bo;
    d.flip_pending = true;
    st.flipped = true;
    ++counters_.flips;
  }
  if (stats) *stats = st;
  return fw::Status::Ok;
}

fw::Status KmsSurface::readRgb(uint8_t*, std::size_t, fw::ErrorText* err) {
  return fail(err, fw::Status::Unsupported, "KMS: no readback from the scan-out surface (use the headless surface)");
}

}  // namespace render
