#include "render/renderer.hpp"

#include <GLES3/gl3.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "firmware/config/capacities.hpp"
#include "render/font5x7.hpp"

namespace render {
namespace {

constexpr float kPi = 3.14159265358979f;

// ---- Shaders -----------------------------------------------------------------------------------------
const char* const kSceneVs = R"(#version 300 es
uniform mat4 u_vp;
uniform mat4 u_model;
uniform float u_point_size;
uniform float u_instanced;
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_nrm;
layout(location = 2) in mat4 a_model;  // per instance (dice), locations 2..5
out vec3 v_nrm;
void main() {
  mat4 model = u_instanced > 0.5 ? a_model : u_model;
  v_nrm = mat3(model) * a_nrm;
  gl_Position = u_vp * (model * vec4(a_pos, 1.0));
  gl_PointSize = u_point_size;
}
)";
const char* const kSceneFs = R"(#version 300 es
precision highp float;
uniform vec3 u_colour;
uniform float u_lit;
uniform vec3 u_light;
in vec3 v_nrm;
out vec4 o_colour;
void main() {
  float lambert = 0.35 + 0.65 * max(dot(normalize(v_nrm), u_light), 0.0);
  o_colour = vec4(u_colour * mix(1.0, lambert, u_lit), 1.0);
}
)";
const char* const kOverlayVs = R"(#version 300 es
uniform vec2 u_size;
layout(location = 0) in vec2 a_px;
void main() { gl_Position = vec4(a_px.x / u_size.x * 2.0 - 1.0, 1.0 - a_px.y / u_size.y * 2.0, 0.0, 1.0); }
)";
const char* const kOverlayFs = R"(#version 300 es
precision mediump float;
uniform vec4 u_colour;
out vec4 o_colour;
void main() { o_colour = u_colour; }
)";
const char* const kCompositeVs = R"(#version 300 es
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
)";
const char* const kCompositeFs = R"(#version 300 es
precision highp float;
uniform sampler2D u_left;
uniform sampler2D u_right;
uniform mat3 u_ml;
uniform mat3 u_mr;
out vec4 o_colour;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  vec3 l = texelFetch(u_left, p, 0).rgb;
  vec3 r = texelFetch(u_right, p, 0).rgb;
  o_colour = vec4(clamp(u_ml * l + u_mr * r, 0.0, 1.0), 1.0);
}
)";

// ---- Meshes (built once in init) ----------------------------------------------------------------------
struct Vertex {
  float p[3];
  float n[3];
};
constexpr uint32_t kMaxMeshVertices = cfg::kMaxMeshVertices;
constexpr uint32_t kMaxMeshIndices = cfg::kMaxMeshIndices;
constexpr int kSphereStacks = 12, kSphereSlices = 16;
constexpr int kPipSegments = 10;

struct Range {
  uint32_t first = 0;  // first index
  uint32_t count = 0;
};

struct MeshBuilder {
  std::array<Vertex, kMaxMeshVertices> v{};
  std::array<uint16_t, kMaxMeshIndices> i{};
  uint32_t nv = 0, ni = 0;
  bool overflow = false;
  uint16_t vertex(hal::Vec3 p, hal::Vec3 n) {
    if (nv >= kMaxMeshVertices) {
      overflow = true;
      return 0;
    }
    v[nv] = Vertex{
        {p.x, p.y, p.z},
        {n.x, n.y, n.z}
    };
    return static_cast<uint16_t>(nv++);
  }
  void index(uint16_t a) {
    if (ni >= kMaxMeshIndices) {
      overflow = true;
      return;
    }
    i[ni++] = a;
  }
  void tri(uint16_t a, uint16_t b, uint16_t c) {
    index(a);
    index(b);
    index(c);
  }
};

// A die's faces: outward normal, two in-face axes, and the value shown (opposite faces sum to 7). Face
// value 1 looks at the viewer (-z) in a die's build pose.
struct Face {
  hal::Vec3 n, u, w;
  int value;
};
constexpr Face kFaces[6] = {
    {{0, 0, -1}, {1, 0, 0},  {0, 1, 0},  1},
    {{0, 0, 1},  {-1, 0, 0}, {0, 1, 0},  6},
    {{0, 1, 0},  {1, 0, 0},  {0, 0, 1},  2},
    {{0, -1, 0}, {1, 0, 0},  {0, 0, -1}, 5},
    {{1, 0, 0},  {0, 0, 1},  {0, 1, 0},  3},
    {{-1, 0, 0}, {0, 0, -1}, {0, 1, 0},  4},
};

Range buildCube(MeshBuilder& b) {
  Range r{b.ni, 0};
  for (const Face& f : kFaces) {
    const hal::Vec3 c = 0.5f * f.n, du = 0.5f * f.u, dw = 0.5f * f.w;
    const uint16_t a = b.vertex(c - du - dw, f.n), bb = b.vertex(c + du - dw, f.n), cc = b.vertex(c + du + dw, f.n),
                   d = b.vertex(c - du + dw, f.n);
    b.tri(a, bb, cc);
    b.tri(a, cc, d);
  }
  r.count = b.ni - r.first;
  return r;
}

Range buildPips(MeshBuilder& b) {
  Range r{b.ni, 0};
  constexpr float q = 0.25f, rad = 0.085f, lift = 0.503f;
  for (const Face& f : kFaces) {
    float spots[6][2];
    int n = 0;
    auto add = [&](float su, float sw) {
      spots[n][0] = su;
      spots[n][1] = sw;
      ++n;
    };
    const int v = f.value;
    if (v % 2 == 1) add(0, 0);
    if (v >= 2) add(-q, -q), add(q, q);
    if (v >= 4) add(-q, q), add(q, -q);
    if (v == 6) add(-q, 0), add(q, 0);
    for (int s = 0; s < n; ++s) {
      const hal::Vec3 c = lift * f.n + spots[s][0] * f.u + spots[s][1] * f.w;
      const uint16_t centre = b.vertex(c, f.n);
      uint16_t first = 0, prev = 0;
      for (int k = 0; k <= kPipSegments; ++k) {
        const float a = 2 * kPi * static_cast<float>(k) / kPipSegments;
        const uint16_t cur =
            k == kPipSegments ? first : b.vertex(c + (rad * std::cos(a)) * f.u + (rad * std::sin(a)) * f.w, f.n);
        if (k == 0) first = cur;
        else b.tri(centre, prev, cur);
        prev = cur;
      }
    }
  }
  r.count = b.ni - r.first;
  return r;
}

Range buildSphere(MeshBuilder& b) {
  Range r{b.ni, 0};
  const uint32_t base = b.nv;
  for (int i = 0; i <= kSphereStacks; ++i) {
    const float th = kPi * static_cast<float>(i) / kSphereStacks;
    for (int j = 0; j <= kSphereSlices; ++j) {
      const float ph = 2 * kPi * static_cast<float>(j) / kSphereSlices;
      const hal::Vec3 p{std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)};
      b.vertex(p, p);
    }
  }
  for (int i = 0; i < kSphereStacks; ++i) {
    for (int j = 0; j < kSphereSlices; ++j) {
      const auto a = static_cast<uint16_t>(base + i * (kSphereSlices + 1) + j);
      const auto c = static_cast<uint16_t>(a + kSphereSlices + 1);
      b.tri(a, c, static_cast<uint16_t>(a + 1));
      b.tri(static_cast<uint16_t>(a + 1), c, static_cast<uint16_t>(c + 1));
    }
  }
  r.count = b.ni - r.first;
  return r;
}

// The table top: a unit quad in the x-z plane (scaled and placed at the table height when drawn).
Range buildTable(MeshBuilder& b) {
  Range r{b.ni, 0};
  const hal::Vec3 up{0, 1, 0};
  const uint16_t a = b.vertex({-0.5f, 0, 0}, up), c = b.vertex({0.5f, 0, 0}, up), d = b.vertex({0.5f, 0, 1}, up),
                 e = b.vertex({-0.5f, 0, 1}, up);
  b.tri(a, c, d);
  b.tri(a, d, e);
  r.count = b.ni - r.first;
  return r;
}

// The unit box's 12 edges as GL_LINES.
Range buildBoxLines(MeshBuilder& b) {
  Range r{b.ni, 0};
  uint16_t c[8];
  for (int k = 0; k < 8; ++k) {
    c[k] = b.vertex({(k & 1) ? 0.5f : -0.5f, (k & 2) ? 0.5f : -0.5f, (k & 4) ? 0.5f : -0.5f}, {0, 0, -1});
  }
  for (int k = 0; k < 8; ++k) {
    for (int bit = 1; bit < 8; bit <<= 1) {
      if (!(k & bit)) {
        b.index(c[k]);
        b.index(c[k | bit]);
      }
    }
  }
  r.count = b.ni - r.first;
  return r;
}

// ---- Small matrix helpers ---------------------------------------------------------------------------
Mat4 translate(float x, float y, float z) {
  Mat4 m;
  m.at(0, 3) = x;
  m.at(1, 3) = y;
  m.at(2, 3) = z;
  return m;
}
Mat4 scale(float sx, float sy, float sz) {
  Mat4 m;
  m.at(0, 0) = sx;
  m.at(1, 1) = sy;
  m.at(2, 2) = sz;
  return m;
}
Mat4 rotZ(float a) {  // counter-clockwise as the viewer sees it (x right, y up)
  Mat4 m;
  m.at(0, 0) = std::cos(a);
  m.at(0, 1) = -std::sin(a);
  m.at(1, 0) = std::sin(a);
  m.at(1, 1) = std::cos(a);
  return m;
}
Mat4 rotY(float a) {
  Mat4 m;
  m.at(0, 0) = std::cos(a);
  m.at(0, 2) = std::sin(a);
  m.at(2, 0) = -std::sin(a);
  m.at(2, 2) = std::cos(a);
  return m;
}
Mat4 rotX(float a) {
  Mat4 m;
  m.at(1, 1) = std::cos(a);
  m.at(1, 2) = -std::sin(a);
  m.at(2, 1) = std::sin(a);
  m.at(2, 2) = std::cos(a);
  return m;
}

bool finite(float v) { return std::isfinite(v); }
bool finite(hal::Vec3 v) { return finite(v.x) && finite(v.y) && finite(v.z); }

// Overlay capacity: characters per frame and one quad (6 vertices, 2 floats each) per lit font pixel,
// plus the backing rectangle.
constexpr uint32_t kOverlayMaxChars = 256;
constexpr uint32_t kOverlayMaxQuads = kOverlayMaxChars * kGlyphWidth * kGlyphHeight + 1;
constexpr uint32_t kOverlayLines = 5;  // the fourth and fifth: RenderConfig::notice, when there is one
constexpr uint32_t kOverlayLineChars = 64;

constexpr float kTableDepthM = 0.80f;  // from the panel to the back board
constexpr float kDieColour[3] = {0.93f, 0.91f, 0.86f};
constexpr float kPipColour[3] = {0.10f, 0.10f, 0.12f};
constexpr float kTableColour[3] = {0.30f, 0.26f, 0.22f};
constexpr float kHandColour[3] = {1.00f, 0.45f, 0.68f};  // the paper's pink hand spheres
constexpr float kBoxColour[3] = {0.35f, 1.00f, 0.35f};
constexpr float kPointColour[3] = {0.95f, 0.85f, 0.30f};

}  // namespace

fw::Status validate(const RenderConfig& c, fw::ErrorText* why) {
  if (validate(c.screen, why) != fw::Status::Ok) return fw::Status::InvalidArg;
  auto bad = [&](const char* w) { return fw::fail(why, fw::Status::InvalidArg, "%s", w); };
  if (!(c.clip.near_m > 0.0f) || !(c.clip.far_m > c.clip.near_m) || c.clip.far_m > 100.0f)
    return bad("clip range must satisfy 0 < near < far <= 100 m");
  if (!(c.eye_separation_m >= 0.0f) || c.eye_separation_m > 0.2f) return bad("eye separation must be 0..0.2 m");
  if (!(c.point_size_px >= 1.0f) || c.point_size_px > 32.0f) return bad("point size must be 1..32 px");
  if (c.overlay_scale < 1 || c.overlay_scale > 8) return bad("overlay scale must be 1..8");
  if (c.gpu_wait_ns <= 0 || c.gpu_wait_ns > 1'000'000'000) return bad("GPU wait bound must be 1 ns..1 s");
  for (float v : c.clear_rgb) {
    if (!(v >= 0.0f && v <= 1.0f)) return bad("clear colour components must be 0..1");
  }
  return fw::Status::Ok;
}

struct Renderer::Impl {
  explicit Impl(hal::Clock& c) : clock(c) {}
  hal::Clock& clock;
  RenderConfig cfg{};
  Surface* surface = nullptr;
  bool ready = false;
  //! The fence of a frame whose bounded wait ran out: the next frame waits for it first, so that at most
  //! one frame is ever queued on the GPU (a slow GPU drops frames instead of piling them up).
  GLsync pending = nullptr;
  RenderCounters counters{};
  rt::EyePositions last_eyes{};
  int64_t last_total_ns = 0;

  // GL objects.
  GLuint scene_prog = 0, overlay_prog = 0, composite_prog = 0;
  GLint u_instanced = -1;
  GLuint inst_vbo = 0;
  uint32_t instances = 0;
  std::array<float, rt::kMaxDice * 16> inst{};
  GLint u_vp = -1, u_model = -1, u_point_size = -1, u_colour = -1, u_lit = -1, u_light = -1;
  GLint uo_size = -1, uo_colour = -1;
  GLint uc_left = -1, uc_right = -1, uc_ml = -1, uc_mr = -1;
  GLuint mesh_vao = 0, mesh_vbo = 0, mesh_ibo = 0;
  GLuint points_vao = 0, points_vbo = 0;
  GLuint overlay_vao = 0, overlay_vbo = 0;
  GLuint empty_vao = 0;
  GLuint eye_fbo[2] = {0, 0}, eye_tex[2] = {0, 0}, eye_depth[2] = {0, 0};
  Range cube{}, pips{}, sphere{}, table{}, box{};

  // CPU staging, reserved with the Impl.
  std::array<float, rt::kMaxScenePoints * 3> points{};
  uint32_t point_count = 0;
  std::array<float, kOverlayMaxQuads * 12> overlay{};
  char lines[kOverlayLines][kOverlayLineChars] = {};
  uint32_t draw_calls = 0;

  fw::Status compile(GLuint* prog, const char* vs, const char* fs, const char* name, fw::ErrorText* err);
  fw::Status createEyeTargets(fw::ErrorText* err);
  void release();
  void resolveEyes(const rt::EyePositions& in, Mat4 vp[2]);
  void drawEye(const Mat4& vp, const rt::SceneSnapshot& s);
  uint32_t buildOverlay(const rt::SceneSnapshot& s);
  void drawOverlay(const rt::SceneSnapshot& s);
  void setColour(const float c[3], float lit) {
    glUniform3f(u_colour, c[0], c[1], c[2]);
    glUniform1f(u_lit, lit);
  }
  void setModel(const Mat4& m) { glUniformMatrix4fv(u_model, 1, GL_FALSE, m.m.data()); }
  void drawRange(GLenum mode, const Range& r) {
    glDrawElements(mode, static_cast<GLsizei>(r.count), GL_UNSIGNED_SHORT,
                   reinterpret_cast<const void*>(static_cast<uintptr_t>(r.first) * sizeof(uint16_t)));
    ++draw_calls;
  }
};

Renderer::Renderer(hal::Clock& clock) : impl_(std::make_unique<Impl>(clock)) {}
Renderer::~Renderer() = default;  // GL objects go with the context; call shutdown() while it is current.

fw::Status Renderer::Impl::compile(GLuint* prog, const char* vs, const char* fs, const char* name, fw::ErrorText* err) {
  GLuint sh[2] = {glCreateShader(GL_VERTEX_SHADER), glCreateShader(GL_FRAGMENT_SHADER)};
  const char* src[2] = {vs, fs};
  for (int k = 0; k < 2; ++k) {
    glShaderSource(sh[k], 1, &src[k], nullptr);
    glCompileShader(sh[k]);
    GLint ok = 0;
    glGetShaderiv(sh[k], GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[160] = {};
      glGetShaderInfoLog(sh[k], sizeof log, nullptr, log);
      glDeleteShader(sh[0]);
      glDeleteShader(sh[1]);
      return fail(err, fw::Status::Unsupported, "GL: %s %s shader does not compile: %s", name,
                  k == 0 ? "vertex" : "fragment", log);
    }
  }
  *prog = glCreateProgram();
  glAttachShader(*prog, sh[0]);
  glAttachShader(*prog, sh[1]);
  glLinkProgram(*prog);
  glDeleteShader(sh[0]);
  glDeleteShader(sh[1]);
  GLint ok = 0;
  glGetProgramiv(*prog, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[160] = {};
    glGetProgramInfoLog(*prog, sizeof log, nullptr, log);
    return fail(err, fw::Status::Unsupported, "GL: %s program does not link: %s", name, log);
  }
  return fw::Status::Ok;
}

fw::Status Renderer::Impl::createEyeTargets(fw::ErrorText* err) {
  const auto w = static_cast<GLsizei>(surface->width()), h = static_cast<GLsizei>(surface->height());
  glGenFramebuffers(2, eye_fbo);
  glGenTextures(2, eye_tex);
  glGenRenderbuffers(2, eye_depth);
  for (int e = 0; e < 2; ++e) {
    glBindTexture(GL_TEXTURE_2D, eye_tex[e]);
    glTexStorage2D(GL_TEXTURE_2D, 1, GL_RGBA8, w, h);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glBindRenderbuffer(GL_RENDERBUFFER, eye_depth[e]);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, eye_fbo[e]);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, eye_tex[e], 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, eye_depth[e]);
    const GLenum st = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (st != GL_FRAMEBUFFER_COMPLETE) {
      return fail(err, fw::Status::IoError, "GL: eye framebuffer %d incomplete (0x%04X)", e, st);
    }
  }
  glBindTexture(GL_TEXTURE_2D, 0);
  return fw::Status::Ok;
}

fw::Status Renderer::init(const RenderConfig& cfg, Surface& surface, fw::ErrorText* err) {
  shutdown();
  Impl& d = *impl_;
  fw::ErrorText why;
  if (validate(cfg, &why) != fw::Status::Ok) return fail(err, fw::Status::InvalidArg, "render config: %s", why.text);
  if (surface.width() == 0 || surface.height() == 0) return fail(err, fw::Status::NotReady, "render: surface not open");
  d.cfg = cfg;
  d.surface = &surface;
  d.counters = RenderCounters{};
  while (glGetError() != GL_NO_ERROR) {
  }
  fw::Status s = d.compile(&d.scene_prog, kSceneVs, kSceneFs, "scene", err);
  if (s == fw::Status::Ok) s = d.compile(&d.overlay_prog, kOverlayVs, kOverlayFs, "overlay", err);
  if (s == fw::Status::Ok) s = d.compile(&d.composite_prog, kCompositeVs, kCompositeFs, "composite", err);
  if (s != fw::Status::Ok) {
    d.release();
    return s;
  }
  d.u_vp = glGetUniformLocation(d.scene_prog, "u_vp");
  d.u_model = glGetUniformLocation(d.scene_prog, "u_model");
  d.u_instanced = glGetUniformLocation(d.scene_prog, "u_instanced");
  d.u_point_size = glGetUniformLocation(d.scene_prog, "u_point_size");
  d.u_colour = glGetUniformLocation(d.scene_prog, "u_colour");
  d.u_lit = glGetUniformLocation(d.scene_prog, "u_lit");
  d.u_light = glGetUniformLocation(d.scene_prog, "u_light");
  d.uo_size = glGetUniformLocation(d.overlay_prog, "u_size");
  d.uo_colour = glGetUniformLocation(d.overlay_prog, "u_colour");
  d.uc_left = glGetUniformLocation(d.composite_prog, "u_left");
  d.uc_right = glGetUniformLocation(d.composite_prog, "u_right");
  d.uc_ml = glGetUniformLocation(d.composite_prog, "u_ml");
  d.uc_mr = glGetUniformLocation(d.composite_prog, "u_mr");

  // Static meshes: built on the heap once (start-up), uploaded, released.
  auto mb = std::make_unique<MeshBuilder>();
  d.cube = buildCube(*mb);
  d.pips = buildPips(*mb);
  d.sphere = buildSphere(*mb);
  d.table = buildTable(*mb);
  d.box = buildBoxLines(*mb);
  if (mb->overflow) {
    d.release();
    return fail(err, fw::Status::NoSpace, "render: static meshes exceed %u vertices / %u indices", kMaxMeshVertices,
                kMaxMeshIndices);
  }
  glGenVertexArrays(1, &d.mesh_vao);
  glBindVertexArray(d.mesh_vao);
  glGenBuffers(1, &d.mesh_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, d.mesh_vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(mb->nv * sizeof(Vertex)), mb->v.data(), GL_STATIC_DRAW);
  glGenBuffers(1, &d.mesh_ibo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, d.mesh_ibo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(mb->ni * sizeof(uint16_t)), mb->i.data(),
               GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex), reinterpret_cast<const void*>(0));
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, sizeof(Vertex), reinterpret_cast<const void*>(offsetof(Vertex, n)));
  // Per-die model matrices (one instance each), streamed once per frame.
  glGenBuffers(1, &d.inst_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, d.inst_vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(sizeof d.inst), nullptr, GL_STREAM_DRAW);
  for (GLuint c = 0; c < 4; ++c) {
    glEnableVertexAttribArray(2 + c);
    glVertexAttribPointer(2 + c, 4, GL_FLOAT, GL_FALSE, 16 * sizeof(float),
                          reinterpret_cast<const void*>(static_cast<uintptr_t>(c * 4 * sizeof(float))));
    glVertexAttribDivisor(2 + c, 1);
  }
  // Debug points: a stream buffer sized for the snapshot's capacity.
  glGenVertexArrays(1, &d.points_vao);
  glBindVertexArray(d.points_vao);
  glGenBuffers(1, &d.points_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, d.points_vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(sizeof d.points), nullptr, GL_STREAM_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), reinterpret_cast<const void*>(0));
  glVertexAttrib3f(1, 0, 0, -1);
  // Overlay quads.
  glGenVertexArrays(1, &d.overlay_vao);
  glBindVertexArray(d.overlay_vao);
  glGenBuffers(1, &d.overlay_vbo);
  glBindBuffer(GL_ARRAY_BUFFER, d.overlay_vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(sizeof d.overlay), nullptr, GL_STREAM_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), reinterpret_cast<const void*>(0));
  glGenVertexArrays(1, &d.empty_vao);
  glBindVertexArray(0);

  s = d.createEyeTargets(err);
  if (s != fw::Status::Ok) {
    d.release();
    return s;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, surface.framebuffer());
  const GLenum e = glGetError();
  if (e != GL_NO_ERROR) {
    d.release();
    return fail(err, fw::Status::IoError, "GL: renderer set-up failed: %s", glErrorName(e));
  }
  d.ready = true;
  return fw::Status::Ok;
}

void Renderer::Impl::release() {
  if (pending != nullptr) glDeleteSync(pending);
  pending = nullptr;
  if (scene_prog) glDeleteProgram(scene_prog);
  if (overlay_prog) glDeleteProgram(overlay_prog);
  if (composite_prog) glDeleteProgram(composite_prog);
  scene_prog = overlay_prog = composite_prog = 0;
  const GLuint vaos[] = {mesh_vao, points_vao, overlay_vao, empty_vao};
  glDeleteVertexArrays(4, vaos);
  const GLuint bufs[] = {mesh_vbo, mesh_ibo, points_vbo, overlay_vbo, inst_vbo};
  glDeleteBuffers(5, bufs);
  inst_vbo = 0;
  mesh_vao = points_vao = overlay_vao = empty_vao = mesh_vbo = mesh_ibo = points_vbo = overlay_vbo = 0;
  glDeleteFramebuffers(2, eye_fbo);
  glDeleteTextures(2, eye_tex);
  glDeleteRenderbuffers(2, eye_depth);
  for (int e = 0; e < 2; ++e) eye_fbo[e] = eye_tex[e] = eye_depth[e] = 0;
  ready = false;
}

void Renderer::shutdown() {
  if (impl_->surface != nullptr) impl_->release();
  impl_->surface = nullptr;
}

void Renderer::setMode(AnaglyphMode m) { impl_->cfg.anaglyph = m; }
void Renderer::setOverlay(bool on) { impl_->cfg.overlay = on; }
const RenderConfig& Renderer::config() const { return impl_->cfg; }
const RenderCounters& Renderer::counters() const { return impl_->counters; }
rt::EyePositions Renderer::lastEyes() const { return impl_->last_eyes; }

void Renderer::Impl::resolveEyes(const rt::EyePositions& in, Mat4 vp[2]) {
  auto place = [&](const rt::EyePositions& e) {
    rt::EyePositions out = e;
    if (cfg.eye_separation_m > 0.0f) {
      const hal::Vec3 mid = 0.5f * (e.left + e.right);
      hal::Vec3 dir = e.right - e.left;
      dir = hal::norm(dir) > 1e-4f ? hal::normalized(dir) : hal::Vec3{1, 0, 0};
      out.left = mid - (0.5f * cfg.eye_separation_m) * dir;
      out.right = mid + (0.5f * cfg.eye_separation_m) * dir;
    }
    return out;
  };
  rt::EyePositions e = place(in);
  bool ok = finite(e.left) && finite(e.right) &&
            viewProjection(cfg.screen, e.left, cfg.clip, &vp[0]) == fw::Status::Ok &&
            viewProjection(cfg.screen, e.right, cfg.clip, &vp[1]) == fw::Status::Ok;
  if (!ok) {
    ++counters.bad_eyes;
    e = place(rt::EyePositions{});
    e.tracked = 0;
    // The default position is in front of the default panel; a calibrated panel far from the origin may
    // still reject it, and then the panel's own normal gives the fallback.
    if (viewProjection(cfg.screen, e.left, cfg.clip, &vp[0]) != fw::Status::Ok ||
        viewProjection(cfg.screen, e.right, cfg.clip, &vp[1]) != fw::Status::Ok) {
      const hal::Vec3 centre = 0.5f * (cfg.screen.pb + cfg.screen.pc);
      const hal::Vec3 n = hal::normalized(hal::cross(cfg.screen.pb - cfg.screen.pa, cfg.screen.pc - cfg.screen.pa));
      const hal::Vec3 eye = centre - 0.6f * n;  // the normal points away from the viewer
      e.left = eye - hal::Vec3{0.032f, 0, 0};
      e.right = eye + hal::Vec3{0.032f, 0, 0};
      if (viewProjection(cfg.screen, e.left, cfg.clip, &vp[0]) != fw::Status::Ok) vp[0] = Mat4{};
      if (viewProjection(cfg.screen, e.right, cfg.clip, &vp[1]) != fw::Status::Ok) vp[1] = Mat4{};
    }
  }
  last_eyes = e;
}

void Renderer::Impl::drawEye(const Mat4& vp, const rt::SceneSnapshot& s) {
  glUseProgram(scene_prog);
  glUniformMatrix4fv(u_vp, 1, GL_FALSE, vp.m.data());
  glBindVertexArray(mesh_vao);
  if (cfg.table && finite(s.table_y)) {
    setColour(kTableColour, 1.0f);
    setModel(translate(0, s.table_y, 0) * scale(1.2f, 1.0f, kTableDepthM));
    drawRange(GL_TRIANGLES, table);
  }
  if (instances > 0) {  // the dice: bodies, then pips, each one instanced draw
    glUniform1f(u_instanced, 1.0f);
    setColour(kDieColour, 1.0f);
    glDrawElementsInstanced(GL_TRIANGLES, static_cast<GLsizei>(cube.count), GL_UNSIGNED_SHORT,
                            reinterpret_cast<const void*>(static_cast<uintptr_t>(cube.first) * sizeof(uint16_t)),
                            static_cast<GLsizei>(instances));
    setColour(kPipColour, 1.0f);
    glDrawElementsInstanced(GL_TRIANGLES, static_cast<GLsizei>(pips.count), GL_UNSIGNED_SHORT,
                            reinterpret_cast<const void*>(static_cast<uintptr_t>(pips.first) * sizeof(uint16_t)),
                            static_cast<GLsizei>(instances));
    draw_calls += 2;
    glUniform1f(u_instanced, 0.0f);
  }
  if (s.hand != 0) {
    const rt::HandBox& hb = s.hand_box;
    if (finite(hb.sphere_radius) && hb.sphere_radius > 0.0f && hb.sphere_radius < 1.0f) {
      setColour(kHandColour, 1.0f);
      for (const hal::Vec3& c : hb.sphere_centres) {
        if (!finite(c)) continue;
        setModel(translate(c.x, c.y, c.z) * scale(hb.sphere_radius, hb.sphere_radius, hb.sphere_radius));
        drawRange(GL_TRIANGLES, sphere);
      }
    }
    if (cfg.hand_box && finite(hb.centre)) {
      Mat4 m = translate(hb.centre.x, hb.centre.y, hb.centre.z);
      Mat4 axes;
      bool ok = true;
      for (int k = 0; k < 3; ++k) {
        const float e = hb.extents[k];
        ok = ok && finite(hb.axes[k]) && finite(e) && e >= 0.0f && e < 10.0f;
        axes.at(0, k) = hb.axes[k].x * e;
        axes.at(1, k) = hb.axes[k].y * e;
        axes.at(2, k) = hb.axes[k].z * e;
      }
      if (ok) {
        setColour(kBoxColour, 0.0f);
        setModel(m * axes);
        drawRange(GL_LINES, box);
      }
    }
  }
  if (cfg.points && point_count > 0) {
    glBindVertexArray(points_vao);
    setColour(kPointColour, 0.0f);
    setModel(Mat4{});
    glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(point_count));
    ++draw_calls;
  }
  glBindVertexArray(0);
}

uint32_t Renderer::Impl::buildOverlay(const rt::SceneSnapshot& s) {
  std::snprintf(lines[0], kOverlayLineChars, "RENDER %5.2f MS  EXEC %5.2f MS", static_cast<double>(last_total_ns) / 1e6,
                static_cast<double>(finite(s.frame_ms) ? s.frame_ms : -1.0f));
  std::snprintf(lines[1], kOverlayLineChars, "MISSES %u  %s  FRAME %llu", s.deadline_misses,
                rt::trackStateName(s.track_state), static_cast<unsigned long long>(s.frame));
  std::snprintf(lines[2], kOverlayLineChars, "%s  GL ERR %llu  DICE %u/%u", anaglyphName(cfg.anaglyph),
                static_cast<unsigned long long>(counters.gl_errors), s.dice_fallen, s.die_count);
  const float px = static_cast<float>(cfg.overlay_scale);
  const float x0 = 6 * px, y0 = 6 * px, line_h = (kGlyphHeight + 3) * px, adv = (kGlyphWidth + 1) * px;
  // The notice on the fourth line, wrapped onto the fifth at a space when it is wider than the screen (or
  // than a line holds); what does not fit there is cut.
  uint32_t fit = kOverlayLineChars - 1;
  const float room = (static_cast<float>(surface->width()) - x0 - 3 * px) / adv;
  if (room < static_cast<float>(fit)) fit = room < 8.0f ? 8u : static_cast<uint32_t>(room);
  const char* notice = cfg.notice ? cfg.notice : "";
  const std::size_t len = std::strlen(notice);
  std::size_t cut = len;
  if (len > fit) {
    cut = fit;
    while (cut > fit / 2 && notice[cut] != ' ') --cut;
    if (notice[cut] != ' ') cut = fit;
  }
  std::snprintf(lines[3], kOverlayLineChars, "%.*s", static_cast<int>(cut), notice);
  const char* rest = notice + cut;
  while (*rest == ' ') ++rest;
  std::snprintf(lines[4], kOverlayLineChars, "%.*s", static_cast<int>(fit), rest);
  uint32_t quads = 0, widest = 0;
  auto quad = [&](float ax, float ay, float bx, float by) {
    if (quads >= kOverlayMaxQuads) return;
    float* q = &overlay[quads++ * 12];
    const float v[12] = {ax, ay, bx, ay, bx, by, ax, ay, bx, by, ax, by};
    std::memcpy(q, v, sizeof v);
  };
  quad(0, 0, 0, 0);  // slot 0: the backing rectangle, filled in below
  uint32_t chars = 0;
  for (uint32_t l = 0; l < kOverlayLines; ++l) {
    uint32_t col = 0;
    for (const char* c = lines[l]; *c != 0 && chars < kOverlayMaxChars; ++c, ++col, ++chars) {
      const uint8_t* g = glyph(*c);
      for (int row = 0; row < kGlyphHeight; ++row) {
        for (int bit = 0; bit < kGlyphWidth; ++bit) {
          if (g[row] & (0x10 >> bit)) {
            const float gx = x0 + static_cast<float>(col) * adv + static_cast<float>(bit) * px;
            const float gy = y0 + static_cast<float>(l) * line_h + static_cast<float>(row) * px;
            quad(gx, gy, gx + px, gy + px);
          }
        }
      }
    }
    widest = col > widest ? col : widest;
  }
  const uint32_t shown = lines[4][0] ? 5 : lines[3][0] ? 4 : 3;
  const float bw = x0 + static_cast<float>(widest) * adv + 3 * px, bh = y0 + static_cast<float>(shown) * line_h;
  const float bg[12] = {0, 0, bw, 0, bw, bh, 0, 0, bw, bh, 0, bh};
  std::memcpy(&overlay[0], bg, sizeof bg);
  return quads;
}

void Renderer::Impl::drawOverlay(const rt::SceneSnapshot& s) {
  const uint32_t quads = buildOverlay(s);
  glDisable(GL_DEPTH_TEST);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glUseProgram(overlay_prog);
  glUniform2f(uo_size, static_cast<float>(surface->width()), static_cast<float>(surface->height()));
  glBindVertexArray(overlay_vao);
  glBindBuffer(GL_ARRAY_BUFFER, overlay_vbo);
  glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(quads * 12 * sizeof(float)), overlay.data());
  glUniform4f(uo_colour, 0.0f, 0.0f, 0.0f, 0.55f);
  glDrawArrays(GL_TRIANGLES, 0, 6);
  glUniform4f(uo_colour, 1.0f, 1.0f, 1.0f, 1.0f);
  glDrawArrays(GL_TRIANGLES, 6, static_cast<GLsizei>((quads - 1) * 6));
  draw_calls += 2;
  glDisable(GL_BLEND);
  glBindVertexArray(0);
}

fw::Status Renderer::render(const rt::SceneSnapshot& s, const rt::EyePositions& eyes, FrameStats* stats) {
  Impl& d = *impl_;
  if (!d.ready) return fw::Status::NotReady;
  const int64_t t0 = d.clock.nowNs();
  d.draw_calls = 0;
  FrameStats fs{};
  if (d.pending != nullptr) {
    // The last frame is still on the GPU: wait for it (bounded), or drop this one.
    const GLenum r = glClientWaitSync(d.pending, GL_SYNC_FLUSH_COMMANDS_BIT, static_cast<GLuint64>(d.cfg.gpu_wait_ns));
    if (r == GL_TIMEOUT_EXPIRED) {
      ++d.counters.gpu_busy_drops;
      fs.gpu_timeout = true;
      fs.total_ns = d.clock.nowNs() - t0;
      if (stats != nullptr) *stats = fs;
      return fw::Status::Timeout;
    }
    glDeleteSync(d.pending);
    d.pending = nullptr;
  }
  // Validate the snapshot's counts and values (bad input is skipped and counted, never drawn).
  if (s.die_count > rt::kMaxDice || s.point_count > rt::kMaxScenePoints || s.circle_count > rt::kMaxHandCircles) {
    ++d.counters.clamped_counts;
  }
  const uint32_t dice = s.die_count < rt::kMaxDice ? s.die_count : rt::kMaxDice;
  d.instances = 0;
  for (uint32_t i = 0; i < dice; ++i) {
    const rt::DieState& die = s.dice[i];
    if (!finite(die.x) || !finite(die.y) || !finite(die.z) || !finite(die.angle) || !(die.size > 0.0f) ||
        die.size > 1.0f) {
      ++d.counters.bad_items;
      continue;
    }
    // A per-die build orientation so that the wall does not show the same face everywhere.
    const Mat4 base = rotY(0.5f * kPi * static_cast<float>(i % 4)) * rotX(0.5f * kPi * static_cast<float>((i / 4) % 3));
    const Mat4 m = translate(die.x, die.y, die.z) * rotZ(die.angle) * base * scale(die.size, die.size, die.size);
    std::memcpy(&d.inst[d.instances * 16], m.m.data(), 16 * sizeof(float));
    ++d.instances;
  }
  if (d.instances > 0) {
    glBindBuffer(GL_ARRAY_BUFFER, d.inst_vbo);
    glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(d.instances * 16 * sizeof(float)), d.inst.data());
  }
  d.point_count = 0;
  if (d.cfg.points) {
    const uint32_t n = s.point_count < rt::kMaxScenePoints ? s.point_count : rt::kMaxScenePoints;
    for (uint32_t i = 0; i < n; ++i) {
      const hal::Vec3 p = s.points[i];
      if (!finite(p)) {
        ++d.counters.bad_items;
        continue;
      }
      d.points[d.point_count * 3 + 0] = p.x;
      d.points[d.point_count * 3 + 1] = p.y;
      d.points[d.point_count * 3 + 2] = p.z;
      ++d.point_count;
    }
    if (d.point_count > 0) {
      glBindBuffer(GL_ARRAY_BUFFER, d.points_vbo);
      glBufferSubData(GL_ARRAY_BUFFER, 0, static_cast<GLsizeiptr>(d.point_count * 3 * sizeof(float)), d.points.data());
    }
  }
  Mat4 vp[2];
  d.resolveEyes(eyes, vp);

  const auto w = static_cast<GLsizei>(d.surface->width()), h = static_cast<GLsizei>(d.surface->height());
  const GLuint target = d.surface->framebuffer();
  glViewport(0, 0, w, h);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  glUseProgram(d.scene_prog);
  const hal::Vec3 light = hal::normalized(hal::Vec3{0.35f, 0.8f, -0.5f});
  glUniform3f(d.u_light, light.x, light.y, light.z);
  glUniform1f(d.u_point_size, d.cfg.point_size_px);
  glUniform1f(d.u_instanced, 0.0f);
  glClearColor(d.cfg.clear_rgb[0], d.cfg.clear_rgb[1], d.cfg.clear_rgb[2], 1.0f);

  switch (d.cfg.anaglyph) {
    case AnaglyphMode::ColourMask:
      glBindFramebuffer(GL_FRAMEBUFFER, target);
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
      glColorMask(GL_TRUE, GL_FALSE, GL_FALSE, GL_TRUE);  // left eye: red
      d.drawEye(vp[0], s);
      glClear(GL_DEPTH_BUFFER_BIT);
      glColorMask(GL_FALSE, GL_TRUE, GL_TRUE, GL_TRUE);  // right eye: cyan
      d.drawEye(vp[1], s);
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      break;
    case AnaglyphMode::LeftOnly:
    case AnaglyphMode::RightOnly:
      glBindFramebuffer(GL_FRAMEBUFFER, target);
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
      d.drawEye(vp[d.cfg.anaglyph == AnaglyphMode::LeftOnly ? 0 : 1], s);
      break;
    case AnaglyphMode::Dubois:
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      for (int e = 0; e < 2; ++e) {
        glBindFramebuffer(GL_FRAMEBUFFER, d.eye_fbo[e]);
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        d.drawEye(vp[e], s);
      }
      glBindFramebuffer(GL_FRAMEBUFFER, target);
      glDisable(GL_DEPTH_TEST);
      glUseProgram(d.composite_prog);
      glActiveTexture(GL_TEXTURE0);
      glBindTexture(GL_TEXTURE_2D, d.eye_tex[0]);
      glActiveTexture(GL_TEXTURE1);
      glBindTexture(GL_TEXTURE_2D, d.eye_tex[1]);
      glUniform1i(d.uc_left, 0);
      glUniform1i(d.uc_right, 1);
      glUniformMatrix3fv(d.uc_ml, 1, GL_TRUE, &kDuboisLeft[0][0]);
      glUniformMatrix3fv(d.uc_mr, 1, GL_TRUE, &kDuboisRight[0][0]);
      glBindVertexArray(d.empty_vao);
      glDrawArrays(GL_TRIANGLES, 0, 3);
      ++d.draw_calls;
      glBindVertexArray(0);
      glActiveTexture(GL_TEXTURE1);
      glBindTexture(GL_TEXTURE_2D, 0);
      glActiveTexture(GL_TEXTURE0);
      glBindTexture(GL_TEXTURE_2D, 0);
      break;
  }
  if (d.cfg.overlay) d.drawOverlay(s);
  fs.submit_ns = d.clock.nowNs() - t0;

  // Bounded wait for the GPU: a fence, never glFinish.
  GLsync fence = glFenceSync(GL_SYNC_GPU_COMMANDS_COMPLETE, 0);
  if (fence != nullptr) {
    const GLenum r = glClientWaitSync(fence, GL_SYNC_FLUSH_COMMANDS_BIT, static_cast<GLuint64>(d.cfg.gpu_wait_ns));
    if (r == GL_TIMEOUT_EXPIRED) {
      d.pending = fence;  // the next frame waits for it
    } else {
      glDeleteSync(fence);
    }
    if (r == GL_TIMEOUT_EXPIRED || r == GL_WAIT_FAILED) {
      fs.gpu_timeout = true;
      ++d.counters.gpu_timeouts;
    }
  }
  for (int k = 0; k < 8; ++k) {
    const GLenum e = glGetError();
    if (e == GL_NO_ERROR) break;
    ++fs.gl_errors;
    ++d.counters.gl_errors;
    d.counters.last_gl_error = e;
  }
  // Hand the frame to the display (KMS: swap and page flip, with its own bounded wait). A frame that is not
  // presented is counted and reported, never taken for one on the screen.
  fs.present = d.surface->present(&fs.present_stats, nullptr);
  if (fs.present != fw::Status::Ok) ++d.counters.present_failures;
  d.counters.display = d.surface->presentCounters();
  fs.total_ns = d.clock.nowNs() - t0;
  fs.draw_calls = d.draw_calls;
  d.last_total_ns = fs.total_ns;
  ++d.counters.frames;
  if (stats != nullptr) *stats = fs;
  if (fs.gl_errors > 0) return fw::Status::IoError;
  if (fs.present != fw::Status::Ok) return fs.present;
  return fs.gpu_timeout ? fw::Status::Timeout : fw::Status::Ok;
}

}  // namespace render
