// OSMesa renderer: one offscreen GL 3.3+ context per Renderer, the scene in vertex and
// texture memory, an FBO with a colour (R8 or RGBA8) and a float depth attachment.
//
// Projection. The vertex shader maps world points to clip space with
//   M = P * T_C_W,  P = [2fx/W  0      (2cx+1)/W-1  0   ]
//                       [0      2fy/H  (2cy+1)/H-1  0   ]
//                       [0      0      0            near]
//                       [0      0      1            0   ]
// in the optical frame (z forward, y down). Window coordinates are then
// x_win = u + 0.5 and y_win = v + 0.5 for the pixel (u, v) of PinholeCamera::project, so
// GL's pixel centres (j + 0.5) are our integer pixel centres, and GL row j (counted from
// the bottom of the framebuffer) is image row v = j: glReadPixels fills a cv::Mat top row
// first without a flip. The y flip reverses the winding, hence glFrontFace(GL_CW).
// Depth is "reversed Z" with an infinite far plane (glClipControl ZERO_TO_ONE): the
// stored depth is d = near / z, in a 32-bit float buffer, so z = near / d is exact to
// float precision at every range (a 24-bit fixed buffer would lose millimetres at 50 m).
#include "active_mvs/sim/renderer.h"
#include "active_mvs/common/validation.h"

#define GL_GLEXT_PROTOTYPES 1
#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include <opencv2/core.hpp>

namespace active_mvs {
namespace sim {
namespace {

const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 pos_W;
layout(location = 1) in vec3 normal_W;
layout(location = 2) in vec2 uv;
uniform mat4 M_clip_W;
out vec3 v_normal_W;
out vec2 v_uv;
out vec2 v_xy_W;
void main() {
  gl_Position = M_clip_W * vec4(pos_W, 1.0);
  v_normal_W = normal_W;
  v_uv = uv;
  v_xy_W = pos_W.xy;
}
)";

const char* kFragmentShader = R"(#version 330 core
in vec3 v_normal_W;
in vec2 v_uv;
in vec2 v_xy_W;
uniform sampler2D tex;
uniform int macro;
uniform vec3 color_rgb;
uniform vec3 sun_W;
uniform float ambient;
uniform float diffuse;
uniform int mono;
layout(location = 0) out vec4 out_color;
void main() {
  vec3 n = normalize(v_normal_W);
  if (!gl_FrontFacing) n = -n;
  float shade = ambient + diffuse * max(dot(n, sun_W), 0.0);
  vec3 c = texture(tex, v_uv).rgb * color_rgb * shade;
  if (macro != 0) {
    // Large-scale brightness variation with frequencies incommensurate with the texture
    // tile, so that a repeated ground tile does not repeat in the image.
    vec2 p = v_xy_W;
    float m = sin(0.131 * p.x + 1.7) * sin(0.113 * p.y + 0.3) +
              0.5 * sin(0.371 * p.x - 0.237 * p.y + 2.1) * sin(0.291 * p.y + 0.413 * p.x);
    c *= 1.0 + 0.12 * m;
  }
  if (mono != 0) {
    float y = dot(c, vec3(0.299, 0.587, 0.114));
    out_color = vec4(y, y, y, 1.0);
  } else {
    out_color = vec4(c, 1.0);
  }
}
)";

typedef void (*ClipControlFn)(GLenum origin, GLenum depth);

struct GpuMesh {
  GLuint vao = 0;
  GLuint vbo = 0;
  GLuint ebo = 0;
  GLsizei index_count = 0;
  GLuint texture = 0;
  Eigen::Vector3f color_rgb = Eigen::Vector3f::Ones();
  bool macro = false;  // the ground: large-scale variation against visible tiling
};

bool compileShader(GLenum type, const char* source, GLuint* shader, std::string* why) {
  *shader = glCreateShader(type);
  glShaderSource(*shader, 1, &source, nullptr);
  glCompileShader(*shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(*shader, GL_COMPILE_STATUS, &ok);
  if (ok == GL_TRUE) return true;
  char log[2048] = {0};
  glGetShaderInfoLog(*shader, sizeof(log) - 1, nullptr, log);
  if (why != nullptr) *why = std::string("renderer: shader does not compile: ") + log;
  return false;
}

}  // namespace

bool Renderer::Config::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(std::isfinite(near_m) && near_m > 0.0)) {
    err << "near_m must be > 0, got " << near_m;
  } else if (!(ambient >= 0.0 && ambient <= 1.0)) {
    err << "ambient must be in [0, 1], got " << ambient;
  } else if (!(diffuse >= 0.0 && diffuse <= 1.0)) {
    err << "diffuse must be in [0, 1], got " << diffuse;
  } else if (!(std::isfinite(noise_stddev) && noise_stddev >= 0.0)) {
    err << "noise_stddev must be >= 0, got " << noise_stddev;
  } else if (motion_blur_samples < 1 || motion_blur_samples > 64) {
    err << "motion_blur_samples must be in [1, 64], got " << motion_blur_samples;
  } else {
    return true;
  }
  return common::invalid(why, err.str());
}

struct Renderer::Impl {
  common::PinholeCamera camera;
  Config config;
  OSMesaContext context = nullptr;
  std::vector<unsigned char> default_buffer;  // OSMesa wants one; we draw into the FBO
  GLuint fbo = 0;
  GLuint color_rb = 0;
  GLuint depth_rb = 0;
  GLuint program = 0;
  GLint loc_M = -1, loc_color = -1, loc_sun = -1, loc_ambient = -1, loc_diffuse = -1, loc_mono = -1,
        loc_tex = -1, loc_macro = -1;
  std::vector<GLuint> textures;  // one per scene texture, plus a white one at the end
  std::vector<GpuMesh> meshes;
  std::size_t triangle_count = 0;
  Eigen::Vector3f sky_rgb = Eigen::Vector3f::Ones();
  Eigen::Vector3f sun_W = Eigen::Vector3f::UnitZ();
  cv::RNG rng;
  std::string gl_info;
  Timing timing;

  ~Impl() {
    if (context == nullptr) return;
    makeCurrent();
    for (GpuMesh& m : meshes) {
      glDeleteVertexArrays(1, &m.vao);
      glDeleteBuffers(1, &m.vbo);
      glDeleteBuffers(1, &m.ebo);
    }
    if (!textures.empty()) glDeleteTextures(static_cast<GLsizei>(textures.size()), textures.data());
    if (program != 0) glDeleteProgram(program);
    if (fbo != 0) glDeleteFramebuffers(1, &fbo);
    if (color_rb != 0) glDeleteRenderbuffers(1, &color_rb);
    if (depth_rb != 0) glDeleteRenderbuffers(1, &depth_rb);
    OSMesaDestroyContext(context);
  }

  bool makeCurrent() {
    if (OSMesaGetCurrentContext() == context) return true;
    return OSMesaMakeCurrent(context, default_buffer.data(), GL_UNSIGNED_BYTE, 1, 1) == GL_TRUE;
  }

  bool init(const Scene& scene, std::string* why) {
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           0,
                           OSMESA_STENCIL_BITS,
                           0,
                           OSMESA_PROFILE,
                           OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
    context = OSMesaCreateContextAttribs(attribs, nullptr);
    if (context == nullptr) {
      *why = "renderer: OSMesaCreateContextAttribs failed (OpenGL 3.3 core not available)";
      return false;
    }
    default_buffer.assign(4, 0);
    if (!makeCurrent()) {
      *why = "renderer: OSMesaMakeCurrent failed";
      return false;
    }
    gl_info = std::string(reinterpret_cast<const char*>(glGetString(GL_RENDERER))) + ", " +
              reinterpret_cast<const char*>(glGetString(GL_VERSION));
    auto clip_control = reinterpret_cast<ClipControlFn>(OSMesaGetProcAddress("glClipControl"));
    if (clip_control == nullptr) {
      *why = "renderer: glClipControl is missing (" + gl_info + ")";
      return false;
    }
    clip_control(GL_LOWER_LEFT, GL_ZERO_TO_ONE);

    // Framebuffer.
    const int w = camera.width();
    const int h = camera.height();
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glGenRenderbuffers(1, &color_rb);
    glBindRenderbuffer(GL_RENDERBUFFER, color_rb);
    glRenderbufferStorage(GL_RENDERBUFFER, config.rgb ? GL_RGBA8 : GL_R8, w, h);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color_rb);
    glGenRenderbuffers(1, &depth_rb);
    glBindRenderbuffer(GL_RENDERBUFFER, depth_rb);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, w, h);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_rb);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE) {
      std::ostringstream s;
      s << "renderer: framebuffer incomplete (status 0x" << std::hex << status << ")";
      *why = s.str();
      return false;
    }
    glViewport(0, 0, w, h);

    // Program.
    GLuint vs = 0, fs = 0;
    if (!compileShader(GL_VERTEX_SHADER, kVertexShader, &vs, why)) return false;
    if (!compileShader(GL_FRAGMENT_SHADER, kFragmentShader, &fs, why)) return false;
    program = glCreateProgram();
    glAttachShader(program, vs);
    glAttachShader(program, fs);
    glLinkProgram(program);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint linked = GL_FALSE;
    glGetProgramiv(program, GL_LINK_STATUS, &linked);
    if (linked != GL_TRUE) {
      *why = "renderer: shader program does not link";
      return false;
    }
    glUseProgram(program);
    loc_M = glGetUniformLocation(program, "M_clip_W");
    loc_color = glGetUniformLocation(program, "color_rgb");
    loc_sun = glGetUniformLocation(program, "sun_W");
    loc_ambient = glGetUniformLocation(program, "ambient");
    loc_diffuse = glGetUniformLocation(program, "diffuse");
    loc_mono = glGetUniformLocation(program, "mono");
    loc_tex = glGetUniformLocation(program, "tex");
    loc_macro = glGetUniformLocation(program, "macro");
    glUniform1i(loc_tex, 0);
    glUniform1i(loc_mono, config.rgb ? 0 : 1);
    glUniform1f(loc_ambient, static_cast<float>(config.ambient));
    glUniform1f(loc_diffuse, static_cast<float>(config.diffuse));
    Eigen::Vector3d sun = scene.sun_direction_W;
    if (!(sun.norm() > 1e-9) || !sun.allFinite()) sun = Eigen::Vector3d::UnitZ();
    sun_W = sun.normalized().cast<float>();
    glUniform3f(loc_sun, sun_W.x(), sun_W.y(), sun_W.z());
    sky_rgb = scene.sky_rgb;

    // Textures (RGB rows top first: t = 0 is row 0), mipmapped; a white one for colour-only meshes.
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    textures.assign(scene.textures.size() + 1, 0);
    glGenTextures(static_cast<GLsizei>(textures.size()), textures.data());
    for (std::size_t i = 0; i <= scene.textures.size(); ++i) {
      glBindTexture(GL_TEXTURE_2D, textures[i]);
      cv::Mat rgb;
      if (i < scene.textures.size()) {
        rgb = scene.textures[i].rgb;
        if (!rgb.isContinuous()) rgb = rgb.clone();
      } else {
        rgb = cv::Mat(1, 1, CV_8UC3, cv::Scalar(255, 255, 255));
      }
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, rgb.cols, rgb.rows, 0, GL_RGB, GL_UNSIGNED_BYTE,
                   rgb.data);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      if (config.mipmaps) {
        glGenerateMipmap(GL_TEXTURE_2D);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
      } else {
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
      }
    }

    // Geometry: interleaved position, normal, uv (8 floats per vertex).
    for (const Mesh& mesh : scene.meshes) {
      if (mesh.indices.empty()) continue;
      std::vector<float> vertices(mesh.positions_W.size() * 8);
      for (std::size_t v = 0; v < mesh.positions_W.size(); ++v) {
        float* out = &vertices[8 * v];
        const Eigen::Vector3f& p = mesh.positions_W[v];
        const Eigen::Vector3f n =
            v < mesh.normals_W.size() ? mesh.normals_W[v] : Eigen::Vector3f::UnitZ();
        const Eigen::Vector2f uv = v < mesh.uvs.size() ? mesh.uvs[v] : Eigen::Vector2f::Zero();
        out[0] = p.x();
        out[1] = p.y();
        out[2] = p.z();
        out[3] = n.x();
        out[4] = n.y();
        out[5] = n.z();
        out[6] = uv.x();
        out[7] = uv.y();
      }
      GpuMesh gm;
      glGenVertexArrays(1, &gm.vao);
      glBindVertexArray(gm.vao);
      glGenBuffers(1, &gm.vbo);
      glBindBuffer(GL_ARRAY_BUFFER, gm.vbo);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)),
                   vertices.data(), GL_STATIC_DRAW);
      glGenBuffers(1, &gm.ebo);
      glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, gm.ebo);
      glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                   static_cast<GLsizeiptr>(mesh.indices.size() * sizeof(std::uint32_t)),
                   mesh.indices.data(), GL_STATIC_DRAW);
      const GLsizei stride = 8 * sizeof(float);
      glEnableVertexAttribArray(0);
      glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(0));
      glEnableVertexAttribArray(1);
      glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, stride,
                            reinterpret_cast<void*>(3 * sizeof(float)));
      glEnableVertexAttribArray(2);
      glVertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, stride,
                            reinterpret_cast<void*>(6 * sizeof(float)));
      glBindVertexArray(0);
      gm.index_count = static_cast<GLsizei>(mesh.indices.size());
      const bool textured = mesh.texture >= 0 && !mesh.uvs.empty() &&
                            mesh.texture < static_cast<int>(scene.textures.size());
      gm.texture = textured ? textures[mesh.texture] : textures.back();
      gm.color_rgb = mesh.color_rgb;
      gm.macro = mesh.role == MeshRole::kGround;
      meshes.push_back(gm);
      triangle_count += mesh.triangleCount();
    }

    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_GREATER);  // reversed Z: nearer is larger
    glClearDepth(0.0);
    glDisable(GL_CULL_FACE);
    glFrontFace(GL_CW);  // the projection flips y
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    rng = cv::RNG(config.noise_seed);
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR) {
      std::ostringstream s;
      s << "renderer: OpenGL error 0x" << std::hex << err << " while uploading the scene";
      *why = s.str();
      return false;
    }
    return true;
  }

  /// Draws the scene seen from T_W_C into the FBO.
  void draw(const common::Transform& T_W_C) {
    const double w = camera.width();
    const double h = camera.height();
    Eigen::Matrix4d P = Eigen::Matrix4d::Zero();
    P(0, 0) = 2.0 * camera.fx() / w;
    P(0, 2) = (2.0 * camera.cx() + 1.0) / w - 1.0;
    P(1, 1) = 2.0 * camera.fy() / h;
    P(1, 2) = (2.0 * camera.cy() + 1.0) / h - 1.0;
    P(2, 3) = config.near_m;
    P(3, 2) = 1.0;
    const Eigen::Matrix4d T_C_W = T_W_C.inverse(Eigen::Isometry).matrix();
    const Eigen::Matrix4f M = (P * T_C_W).cast<float>();  // column major, as GL wants
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glUseProgram(program);
    glUniformMatrix4fv(loc_M, 1, GL_FALSE, M.data());
    glClearColor(sky_rgb.x(), sky_rgb.y(), sky_rgb.z(), 1.0f);
    if (!config.rgb) {
      const float y = 0.299f * sky_rgb.x() + 0.587f * sky_rgb.y() + 0.114f * sky_rgb.z();
      glClearColor(y, y, y, 1.0f);
    }
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glActiveTexture(GL_TEXTURE0);
    for (const GpuMesh& m : meshes) {
      glBindTexture(GL_TEXTURE_2D, m.texture);
      glUniform3f(loc_color, m.color_rgb.x(), m.color_rgb.y(), m.color_rgb.z());
      glUniform1i(loc_macro, m.macro ? 1 : 0);
      glBindVertexArray(m.vao);
      glDrawElements(GL_TRIANGLES, m.index_count, GL_UNSIGNED_INT, nullptr);
    }
    glBindVertexArray(0);
  }

  cv::Mat readImage() {
    cv::Mat image;
    if (config.rgb) {
      image.create(camera.height(), camera.width(), CV_8UC3);
      glReadPixels(0, 0, camera.width(), camera.height(), GL_RGB, GL_UNSIGNED_BYTE, image.data);
    } else {
      image.create(camera.height(), camera.width(), CV_8UC1);
      glReadPixels(0, 0, camera.width(), camera.height(), GL_RED, GL_UNSIGNED_BYTE, image.data);
    }
    return image;
  }

  cv::Mat readDepth() {
    cv::Mat depth(camera.height(), camera.width(), CV_32FC1);
    glReadPixels(0, 0, camera.width(), camera.height(), GL_DEPTH_COMPONENT, GL_FLOAT, depth.data);
    const float near = static_cast<float>(config.near_m);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    float* d = depth.ptr<float>();
    const std::size_t n = depth.total();
    for (std::size_t i = 0; i < n; ++i) d[i] = d[i] > 0.f ? near / d[i] : nan;
    return depth;
  }

  void addNoise(cv::Mat* image) {
    if (config.noise_stddev <= 0.0) return;
    cv::Mat noise(image->size(), CV_MAKETYPE(CV_16S, image->channels()));
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0.0), cv::Scalar::all(config.noise_stddev));
    cv::Mat sum;
    cv::add(*image, noise, sum, cv::noArray(), CV_16S);
    sum.convertTo(*image, image->type());  // saturates to [0, 255]
  }
};

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;

std::unique_ptr<Renderer> Renderer::create(const common::PinholeCamera& camera, const Scene& scene,
                                           const Config& config, std::string* why) {
  std::string reason;
  if (!camera.isValid(&reason)) {
    if (why != nullptr) *why = "renderer: camera: " + reason;
    return nullptr;
  }
  if (!config.isValid(&reason)) {
    if (why != nullptr) *why = "renderer: config: " + reason;
    return nullptr;
  }
  if (!scene.isValid(&reason)) {
    if (why != nullptr) *why = "renderer: scene '" + scene.name + "': " + reason;
    return nullptr;
  }
  auto impl = std::make_unique<Impl>();
  impl->camera = camera;
  impl->config = config;
  if (!impl->init(scene, &reason)) {
    if (why != nullptr) *why = reason;
    return nullptr;
  }
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

RenderedView Renderer::render(const common::Transform& T_W_C, bool want_depth) {
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  RenderedView view;
  const Clock::time_point t0 = Clock::now();
  impl_->makeCurrent();
  impl_->draw(T_W_C);
  glFinish();  // llvmpipe rasterises lazily: finish here so the timing split is honest
  const Clock::time_point t1 = Clock::now();
  view.image = impl_->readImage();
  const Clock::time_point t2 = Clock::now();
  if (want_depth) view.depth_m = impl_->readDepth();
  const Clock::time_point t3 = Clock::now();
  impl_->addNoise(&view.image);
  impl_->timing.draw_ms = ms(t0, t1);
  impl_->timing.image_readback_ms = ms(t1, t2);
  impl_->timing.depth_readback_ms = ms(t2, t3);
  return view;
}

RenderedView Renderer::renderMotion(const common::Transform& T_W_C_open,
                                    const common::Transform& T_W_C_close, bool want_depth) {
  const int n = impl_->config.motion_blur_samples;
  const common::Transform T_W_C_mid = common::interpolate(T_W_C_open, T_W_C_close, 0.5);
  if (n <= 1) return render(T_W_C_mid, want_depth);
  std::vector<common::Transform> samples;
  for (int i = 0; i < n; ++i)
    samples.push_back(common::interpolate(T_W_C_open, T_W_C_close, (i + 0.5) / n));
  return renderAveraged(samples, T_W_C_mid, want_depth);
}

RenderedView Renderer::renderAveraged(const std::vector<common::Transform>& T_W_C_samples,
                                      const common::Transform& T_W_C_depth, bool want_depth) {
  if (T_W_C_samples.size() <= 1)
    return render(T_W_C_samples.empty() ? T_W_C_depth : T_W_C_samples.front(), want_depth);
  impl_->makeCurrent();
  cv::Mat sum;
  for (const common::Transform& T_W_C : T_W_C_samples) {
    impl_->draw(T_W_C);
    cv::Mat img = impl_->readImage();
    if (sum.empty()) sum = cv::Mat::zeros(img.size(), CV_MAKETYPE(CV_32F, img.channels()));
    cv::Mat img_f;
    img.convertTo(img_f, sum.type());
    sum += img_f;
  }
  RenderedView view;
  sum.convertTo(view.image, CV_MAKETYPE(CV_8U, sum.channels()),
                1.0 / static_cast<double>(T_W_C_samples.size()));
  if (want_depth) {
    impl_->draw(T_W_C_depth);
    view.depth_m = impl_->readDepth();
  }
  impl_->addNoise(&view.image);
  return view;
}

const Renderer::Timing& Renderer::lastTiming() const { return impl_->timing; }
const common::PinholeCamera& Renderer::camera() const { return impl_->camera; }
const Renderer::Config& Renderer::config() const { return impl_->config; }
std::size_t Renderer::triangleCount() const { return impl_->triangle_count; }
std::string Renderer::glInfo() const { return impl_->gl_info; }

StereoRigConfig StereoRigConfig::forwardStereo(const common::PinholeCamera& camera,
                                               double baseline_m, double pitch_down_rad,
                                               const Eigen::Vector3d& p_B_center) {
  StereoRigConfig rig;
  rig.camera = camera;
  const Eigen::Matrix3d R_B_C = common::R_body_optical(pitch_down_rad);
  rig.T_B_CL = common::Transform::Identity();
  rig.T_B_CL.linear() = R_B_C;
  rig.T_B_CL.translation() = p_B_center + Eigen::Vector3d(0.0, 0.5 * baseline_m, 0.0);
  rig.T_B_CR = rig.T_B_CL;
  rig.T_B_CR.translation() = p_B_center - Eigen::Vector3d(0.0, 0.5 * baseline_m, 0.0);
  return rig;
}

bool StereoRigConfig::isValid(std::string* why) const {
  std::string reason;
  if (!camera.isValid(&reason)) return common::invalid(why, "camera: " + reason);
  if (!common::isValidTransform(T_B_CL) || !common::isValidTransform(T_B_CR))
    return common::invalid(why, "T_B_CL / T_B_CR must be finite rigid transforms");
  return true;
}

std::unique_ptr<StereoRenderer> StereoRenderer::create(const StereoRigConfig& rig,
                                                       const Scene& scene,
                                                       const Renderer::Config& config,
                                                       std::string* why) {
  std::string reason;
  if (!rig.isValid(&reason)) {
    if (why != nullptr) *why = "stereo rig: " + reason;
    return nullptr;
  }
  std::unique_ptr<Renderer> renderer = Renderer::create(rig.camera, scene, config, why);
  if (!renderer) return nullptr;
  return std::unique_ptr<StereoRenderer>(new StereoRenderer(rig, std::move(renderer)));
}

StereoFrame StereoRenderer::render(const common::Transform& T_W_B, bool want_depth) {
  StereoFrame frame;
  frame.T_W_CL = T_W_B * rig_.T_B_CL;
  frame.T_W_CR = T_W_B * rig_.T_B_CR;
  RenderedView left = renderer_->render(frame.T_W_CL, want_depth);
  RenderedView right = renderer_->render(frame.T_W_CR, false);
  frame.left = left.image;
  frame.depth_left_m = left.depth_m;
  frame.right = right.image;
  return frame;
}

StereoFrame StereoRenderer::renderMotion(const common::Transform& T_W_B_open,
                                         const common::Transform& T_W_B_close, bool want_depth) {
  const int n = std::max(1, renderer_->config().motion_blur_samples);
  const common::Transform T_W_B_mid = common::interpolate(T_W_B_open, T_W_B_close, 0.5);
  if (n == 1) return render(T_W_B_mid, want_depth);
  // The body moves; the cameras are rigid on it: interpolate the body, then mount.
  std::vector<common::Transform> left, right;
  for (int i = 0; i < n; ++i) {
    const common::Transform T_W_B = common::interpolate(T_W_B_open, T_W_B_close, (i + 0.5) / n);
    left.push_back(T_W_B * rig_.T_B_CL);
    right.push_back(T_W_B * rig_.T_B_CR);
  }
  StereoFrame frame;
  frame.T_W_CL = T_W_B_mid * rig_.T_B_CL;
  frame.T_W_CR = T_W_B_mid * rig_.T_B_CR;
  RenderedView l = renderer_->renderAveraged(left, frame.T_W_CL, want_depth);
  RenderedView r = renderer_->renderAveraged(right, frame.T_W_CR, false);
  frame.left = l.image;
  frame.depth_left_m = l.depth_m;
  frame.right = r.image;
  return frame;
}

}  // namespace sim
}  // namespace active_mvs
