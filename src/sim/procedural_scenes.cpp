// Procedural target structures: `church` (richly textured), `capitol` (weakly textured)
// and `small` (a house for fast tests). World frame: x east, y north, z up; the
// structures stand on z = 0 around the origin. Every face gets its own texture (its own
// seed), so nothing repeats across a facade.
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "scene_internal.h"

namespace active_mvs {
namespace sim {
namespace {

using Eigen::Vector3f;
using internal::FacadeStyle;
using internal::MeshBuilder;
using internal::Opening;

constexpr double kPi = 3.14159265358979323846;

/// Reads the generator parameters with defaults; rejects unknown names and bad values.
class Params {
 public:
  Params(const std::string& type, const GeneratorParams& given) : type_(type), given_(given) {}
  double get(const std::string& name, double def, double lo, double hi) {
    known_.insert(name);
    auto it = given_.find(name);
    if (it == given_.end()) return def;
    if (!(std::isfinite(it->second) && it->second >= lo && it->second <= hi)) {
      std::ostringstream s;
      s << "generator." << name << " must be in [" << lo << ", " << hi << "] for '" << type_
        << "', got " << it->second;
      error_ = s.str();
      return def;
    }
    return it->second;
  }
  /// False (with the message) if a value was out of range or a name is unknown.
  bool ok(std::string* why) const {
    if (!error_.empty()) {
      *why = error_;
      return false;
    }
    for (const auto& kv : given_) {
      if (known_.count(kv.first) == 0) {
        std::ostringstream s;
        s << "generator." << kv.first << ": unknown parameter for '" << type_ << "' (known:";
        for (const std::string& k : known_) s << " " << k;
        s << ")";
        *why = s.str();
        return false;
      }
    }
    return true;
  }

 private:
  std::string type_;
  GeneratorParams given_;
  std::set<std::string> known_;
  std::string error_;
};

int addTexture(Scene* scene, const std::string& name, const cv::Mat& rgb) {
  scene->textures.push_back(Texture{name, rgb});
  return static_cast<int>(scene->textures.size()) - 1;
}

/// Builds faces with their own textures into a MeshBuilder.
class Builder {
 public:
  Builder(Scene* scene, std::uint64_t seed, double texel_m)
      : scene_(scene), seed_(seed), texel_m_(texel_m) {}

  std::uint64_t nextSeed() { return seed_ * 1000003ull + (++counter_) * 7919ull; }

  /// A vertical wall seen from outside from p0 (bottom left) to p1 (bottom right), from z0
  /// up to z0 + height, with an optional gable triangle of gable_m on top. paint(w_m, h_m)
  /// gives the texture covering the whole face (rows from the top).
  template <typename Paint>
  void wall(const std::string& name, const Vector3f& p0, const Vector3f& p1, float height,
            float gable_m, Paint paint) {
    const Vector3f up = Vector3f::UnitZ();
    const float length = (p1 - p0).norm();
    const Vector3f u = (p1 - p0) / length;
    const float total = height + gable_m;
    const int tex = addTexture(scene_, name, paint(length, total));
    builder_.begin(name, tex, Vector3f::Ones());
    std::vector<Vector3f> corners = {p0, p1, p1 + up * height};
    if (gable_m > 0.f) corners.push_back(0.5f * (p0 + p1) + up * total);
    corners.push_back(p0 + up * height);
    builder_.addPolygon(corners, p0 + up * total, u, length, -up, total);
  }

  /// A planar quad (a roof slope): eave from a to b, ridge from c (above b) to d (above a),
  /// counter-clockwise from outside; textured from the ridge down.
  template <typename Paint>
  void slope(const std::string& name, const Vector3f& a, const Vector3f& b, const Vector3f& c,
             const Vector3f& d, Paint paint) {
    const float length = (b - a).norm();
    const Vector3f u = (b - a) / length;
    // Down-slope direction in the plane, perpendicular to the eave.
    Vector3f down = (a - d) - u * u.dot(a - d);
    const float slant = down.norm();
    down /= slant;
    const int tex = addTexture(scene_, name, paint(length, slant));
    builder_.begin(name, tex, Vector3f::Ones());
    std::vector<Vector3f> corners = {a, b, c, d};
    if ((c - d).norm() < 1e-4f) corners = {a, b, c};  // a pyramid face
    // Origin: the point on the ridge line above a.
    builder_.addPolygon(corners, a - down * slant, u, length, down, slant);
  }

  /// A horizontal rectangle (flat roof) at height z, facing up (or down).
  template <typename Paint>
  void flat(const std::string& name, float x0, float x1, float y0, float y1, float z, Paint paint,
            bool facing_down = false) {
    const int tex = addTexture(scene_, name, paint(x1 - x0, y1 - y0));
    builder_.begin(name, tex, Vector3f::Ones());
    std::vector<Vector3f> corners = {{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}};
    if (facing_down) std::reverse(corners.begin(), corners.end());
    builder_.addPolygon(corners, {x0, y1, z}, Vector3f::UnitX(), x1 - x0, -Vector3f::UnitY(),
                        y1 - y0);
  }

  /// The four walls of an axis-aligned box (and its top if top_paint is given).
  template <typename Paint>
  void boxWalls(const std::string& name, float x0, float x1, float y0, float y1, float z0, float z1,
                Paint paint) {
    wall(name + "_s", {x0, y0, z0}, {x1, y0, z0}, z1 - z0, 0.f, paint);
    wall(name + "_e", {x1, y0, z0}, {x1, y1, z0}, z1 - z0, 0.f, paint);
    wall(name + "_n", {x1, y1, z0}, {x0, y1, z0}, z1 - z0, 0.f, paint);
    wall(name + "_w", {x0, y1, z0}, {x0, y0, z0}, z1 - z0, 0.f, paint);
  }

  /// A vertical cylinder (no caps) with smooth normals; texture wrapped once around.
  template <typename Paint>
  void cylinder(const std::string& name, const Vector3f& base, float radius, float height,
                int segments, Paint paint) {
    const float circumference = static_cast<float>(2.0 * kPi) * radius;
    const int tex = addTexture(scene_, name, paint(circumference, height));
    builder_.begin(name, tex, Vector3f::Ones());
    for (int i = 0; i <= segments; ++i) {
      const float a = static_cast<float>(2.0 * kPi * i / segments);
      const Vector3f n(std::cos(a), std::sin(a), 0.f);
      const float s = static_cast<float>(i) / segments;
      builder_.addVertex(base + radius * n + Vector3f(0, 0, height), n, {s, 0.f});
      builder_.addVertex(base + radius * n, n, {s, 1.f});
    }
    for (int i = 0; i < segments; ++i) {
      const std::uint32_t t0 = 2 * i, b0 = 2 * i + 1, t1 = 2 * i + 2, b1 = 2 * i + 3;
      builder_.addTriangle(b0, b1, t1);
      builder_.addTriangle(b0, t1, t0);
    }
  }

  /// A spherical cap (dome) of the given radius centred at c, from elevation 0 to
  /// max_elev_rad, smooth normals; texture: longitude across, latitude down from the top.
  template <typename Paint>
  void dome(const std::string& name, const Vector3f& c, float radius, double max_elev_rad,
            int segments, int rings, Paint paint) {
    const float circumference = static_cast<float>(2.0 * kPi) * radius;
    const float arc = static_cast<float>(max_elev_rad) * radius;
    const int tex = addTexture(scene_, name, paint(circumference, arc));
    builder_.begin(name, tex, Vector3f::Ones());
    for (int r = 0; r <= rings; ++r) {
      const double elev = max_elev_rad * r / rings;
      for (int i = 0; i <= segments; ++i) {
        const double a = 2.0 * kPi * i / segments;
        const Vector3f n(static_cast<float>(std::cos(elev) * std::cos(a)),
                         static_cast<float>(std::cos(elev) * std::sin(a)),
                         static_cast<float>(std::sin(elev)));
        builder_.addVertex(c + radius * n, n,
                           {static_cast<float>(i) / segments, 1.f - static_cast<float>(r) / rings});
      }
    }
    const std::uint32_t row = segments + 1;
    for (int r = 0; r < rings; ++r) {
      for (int i = 0; i < segments; ++i) {
        const std::uint32_t a = r * row + i, b = a + 1, d = a + row, e = d + 1;
        builder_.addTriangle(a, b, e);
        builder_.addTriangle(a, e, d);
      }
    }
  }

  void finish() {
    for (Mesh& m : builder_.meshes()) scene_->meshes.push_back(std::move(m));
    builder_.meshes().clear();
  }
  double texel() const { return texel_m_; }

 private:
  Scene* scene_;
  std::uint64_t seed_;
  double texel_m_;
  int counter_ = 0;
  MeshBuilder builder_;
};

/// Arched windows along a wall of length_m, total height total_m, sill at sill_m above
/// the bottom: centres from x_first every spacing_m; skipped where skip(x_centre) holds.
template <typename Skip>
std::vector<Opening> windowRow(double length_m, double total_m, double sill_m, double w_m,
                               double h_m, double x_first, double spacing_m, Skip skip,
                               bool glass = true) {
  std::vector<Opening> out;
  for (double xc = x_first; xc + 0.5 * w_m < length_m - 0.3; xc += spacing_m) {
    if (skip(xc)) continue;
    Opening o;
    o.x_m = xc - 0.5 * w_m;
    o.w_m = w_m;
    o.h_m = h_m;
    o.y_m = total_m - sill_m - h_m;
    o.glass = glass;
    out.push_back(o);
  }
  return out;
}

bool generateChurch(const GeneratorParams& given, Scene* scene, std::string* why) {
  Params p("church", given);
  const auto seed = static_cast<std::uint64_t>(p.get("seed", 1, 0, 1e9));
  const double texel = p.get("texel_m", 0.025, 0.01, 0.5);
  const double detail = p.get("detail", 1.0, 0.0, 4.0);
  if (!p.ok(why)) return false;

  FacadeStyle style;
  style.fine_contrast *= detail;
  style.block_contrast *= std::min(detail, 1.5);
  Builder b(scene, seed, texel);
  auto masonry = [&](std::vector<Opening> openings) {
    return [&b, &style, openings, texel](float w, float h) {
      return internal::paintMasonry(w, h, texel, style, openings, b.nextSeed());
    };
  };
  auto none = [](double) { return false; };
  const Vector3f tile_rgb(0.55f, 0.28f, 0.19f);
  const Vector3f slate_rgb(0.30f, 0.33f, 0.37f);
  auto tiles = [&](const Vector3f& rgb) {
    return [&b, rgb, texel](float w, float h) {
      return internal::paintRoofTiles(w, h, texel, rgb, b.nextSeed());
    };
  };

  // Nave: x in [-10, 18], y in [-6, 6], eaves 12 m, ridge 18 m.
  const float eave = 12.f, gable = 6.f;
  auto in_transept = [](double x_world) { return x_world > 1.2 && x_world < 14.8; };
  {
    // South wall, left end at x = -10.
    auto skip_s = [&](double xc) { return in_transept(-10.0 + xc); };
    b.wall("nave_south", {-10, -6, 0}, {18, -6, 0}, eave, 0.f,
           masonry(windowRow(28, eave, 3.5, 1.6, 5.5, 2.0, 3.5, skip_s)));
    // North wall seen from the north: left end at x = 18.
    auto skip_n = [&](double xc) { return in_transept(18.0 - xc); };
    b.wall("nave_north", {18, 6, 0}, {-10, 6, 0}, eave, 0.f,
           masonry(windowRow(28, eave, 3.5, 1.6, 5.5, 2.0, 3.5, skip_n)));
    Opening east;
    east.x_m = 6.0 - 1.6;
    east.w_m = 3.2;
    east.h_m = 8.0;
    east.y_m = eave + gable - 3.0 - 8.0;
    b.wall("nave_east", {18, -6, 0}, {18, 6, 0}, eave, gable, masonry({east}));
    b.wall("nave_west", {-10, 6, 0}, {-10, -6, 0}, eave, gable, masonry({}));
    b.slope("nave_roof_s", {-10, -6, eave}, {18, -6, eave}, {18, 0, eave + gable},
            {-10, 0, eave + gable}, tiles(tile_rgb));
    b.slope("nave_roof_n", {18, 6, eave}, {-10, 6, eave}, {-10, 0, eave + gable},
            {18, 0, eave + gable}, tiles(tile_rgb));
    // Buttresses between the windows of the nave's side walls.
    int k = 0;
    for (float x : {-8.25f, -4.75f, -1.25f, 15.75f}) {
      for (int side : {-1, 1}) {
        const float y_in = 6.f * side, y_out = 7.f * side;
        const float y0 = std::min(y_in, y_out), y1 = std::max(y_in, y_out);
        const float h = 8.5f;
        const std::string n = "buttress" + std::to_string(k++);
        if (side < 0) {
          b.wall(n + "_s", {x - 0.45f, y0, 0}, {x + 0.45f, y0, 0}, h, 0.f, masonry({}));
        } else {
          b.wall(n + "_n", {x + 0.45f, y1, 0}, {x - 0.45f, y1, 0}, h, 0.f, masonry({}));
        }
        b.wall(n + "_e", {x + 0.45f, y0, 0}, {x + 0.45f, y1, 0}, h, 0.f, masonry({}));
        b.wall(n + "_w", {x - 0.45f, y1, 0}, {x - 0.45f, y0, 0}, h, 0.f, masonry({}));
        b.flat(n + "_top", x - 0.45f, x + 0.45f, y0, y1, h, masonry({}));
      }
    }
  }
  // Transept: x in [2, 14], y in [-14, 14], ridge along y.
  {
    Opening big;
    big.x_m = 6.0 - 1.5;
    big.w_m = 3.0;
    big.h_m = 7.5;
    big.y_m = eave + gable - 3.2 - 7.5;
    Opening left = big, right = big;
    left.w_m = right.w_m = 1.4;
    left.h_m = right.h_m = 5.0;
    left.y_m = right.y_m = eave + gable - 3.5 - 5.0;
    left.x_m = 1.6;
    right.x_m = 12.0 - 1.6 - 1.4;
    b.wall("transept_south", {2, -14, 0}, {14, -14, 0}, eave, gable, masonry({big, left, right}));
    b.wall("transept_north", {14, 14, 0}, {2, 14, 0}, eave, gable, masonry({big, left, right}));
    auto side_windows = windowRow(8, eave, 3.5, 1.5, 5.0, 4.0, 10.0, none);
    b.wall("transept_east_s", {14, -14, 0}, {14, -6, 0}, eave, 0.f, masonry(side_windows));
    b.wall("transept_east_n", {14, 6, 0}, {14, 14, 0}, eave, 0.f, masonry(side_windows));
    b.wall("transept_west_s", {2, -6, 0}, {2, -14, 0}, eave, 0.f, masonry(side_windows));
    b.wall("transept_west_n", {2, 14, 0}, {2, 6, 0}, eave, 0.f, masonry(side_windows));
    b.slope("transept_roof_e", {14, -14, eave}, {14, 14, eave}, {8, 14, eave + gable},
            {8, -14, eave + gable}, tiles(tile_rgb));
    b.slope("transept_roof_w", {2, 14, eave}, {2, -14, eave}, {8, -14, eave + gable},
            {8, 14, eave + gable}, tiles(tile_rgb));
  }
  // Tower: x in [-18, -10], y in [-4, 4], 22 m, with a spire to 30 m.
  {
    const float top = 22.f;
    auto tower_openings = [&](bool door) {
      std::vector<Opening> o;
      Opening belfry;
      belfry.w_m = 1.2;
      belfry.h_m = 3.0;
      belfry.y_m = 2.0;
      belfry.glass = false;
      for (double xc : {2.4, 5.6}) {
        belfry.x_m = xc - 0.6;
        o.push_back(belfry);
      }
      Opening mid;
      mid.w_m = 1.0;
      mid.h_m = 2.6;
      mid.x_m = 3.5;
      mid.y_m = top - 10.0 - 2.6;
      o.push_back(mid);
      if (door) {
        Opening d;
        d.w_m = 2.2;
        d.h_m = 4.0;
        d.x_m = 4.0 - 1.1;
        d.y_m = top - 4.0;
        d.glass = false;
        o.push_back(d);
      }
      return o;
    };
    b.wall("tower_south", {-18, -4, 0}, {-10, -4, 0}, top, 0.f, masonry(tower_openings(false)));
    b.wall("tower_east", {-10, -4, 0}, {-10, 4, 0}, top, 0.f, masonry(tower_openings(false)));
    b.wall("tower_north", {-10, 4, 0}, {-18, 4, 0}, top, 0.f, masonry(tower_openings(false)));
    b.wall("tower_west", {-18, 4, 0}, {-18, -4, 0}, top, 0.f, masonry(tower_openings(true)));
    const Vector3f apex(-14, 0, 30);
    b.slope("spire_s", {-18, -4, top}, {-10, -4, top}, apex, apex, tiles(slate_rgb));
    b.slope("spire_e", {-10, -4, top}, {-10, 4, top}, apex, apex, tiles(slate_rgb));
    b.slope("spire_n", {-10, 4, top}, {-18, 4, top}, apex, apex, tiles(slate_rgb));
    b.slope("spire_w", {-18, 4, top}, {-18, -4, top}, apex, apex, tiles(slate_rgb));
  }
  b.finish();
  return true;
}

bool generateCapitol(const GeneratorParams& given, Scene* scene, std::string* why) {
  Params p("capitol", given);
  const auto seed = static_cast<std::uint64_t>(p.get("seed", 1, 0, 1e9));
  const double texel = p.get("texel_m", 0.03, 0.01, 0.5);
  const double contrast = p.get("contrast", 0.015, 0.0, 0.5);
  const double segments_d = p.get("segments", 48, 8, 512);
  if (!p.ok(why)) return false;
  const int segments = static_cast<int>(segments_d);

  Builder b(scene, seed, texel);
  const Vector3f white(0.90f, 0.89f, 0.85f);
  auto stucco = [&](std::vector<Opening> openings,
                    const Vector3f& rgb = Vector3f(0.90f, 0.89f, 0.85f)) {
    return [&b, openings, rgb, texel, contrast](float w, float h) {
      return internal::paintStucco(w, h, texel, rgb, contrast, openings, b.nextSeed());
    };
  };
  auto grid = [](double length, double total, double spacing, std::vector<double> sills, double w,
                 double h) {
    std::vector<Opening> out;
    const int n = static_cast<int>(std::floor((length - 2.0) / spacing));
    const double x_first = 0.5 * (length - (n - 1) * spacing);
    for (int i = 0; i < n; ++i) {
      for (double sill : sills) {
        Opening o;
        o.arched = false;
        o.glass = false;
        o.w_m = w;
        o.h_m = h;
        o.x_m = x_first + i * spacing - 0.5 * w;
        o.y_m = total - sill - h;
        out.push_back(o);
      }
    }
    return out;
  };
  // Main block x in [-25, 25], y in [-12, 12], 14 m; rear wing y in [12, 23], 12 m.
  const float h_main = 14.f;
  b.wall("main_south", {-25, -12, 0}, {25, -12, 0}, h_main, 0.f,
         stucco(grid(50, h_main, 4.0, {2.5, 8.5}, 1.4, 2.6)));
  b.wall("main_east", {25, -12, 0}, {25, 12, 0}, h_main, 0.f,
         stucco(grid(24, h_main, 4.0, {2.5, 8.5}, 1.4, 2.6)));
  b.wall("main_north", {25, 12, 0}, {-25, 12, 0}, h_main, 0.f,
         stucco(grid(50, h_main, 4.0, {2.5, 8.5}, 1.4, 2.6)));
  b.wall("main_west", {-25, 12, 0}, {-25, -12, 0}, h_main, 0.f,
         stucco(grid(24, h_main, 4.0, {2.5, 8.5}, 1.4, 2.6)));
  b.flat("main_roof", -25, 25, -12, 12, h_main, stucco({}, Vector3f(0.62f, 0.62f, 0.6f)));
  const float h_wing = 12.f;
  b.wall("wing_east", {12, 12, 0}, {12, 23, 0}, h_wing, 0.f,
         stucco(grid(11, h_wing, 4.0, {2.5, 7.5}, 1.4, 2.6)));
  b.wall("wing_north", {12, 23, 0}, {-12, 23, 0}, h_wing, 0.f,
         stucco(grid(24, h_wing, 4.0, {2.5, 7.5}, 1.4, 2.6)));
  b.wall("wing_west", {-12, 23, 0}, {-12, 12, 0}, h_wing, 0.f,
         stucco(grid(11, h_wing, 4.0, {2.5, 7.5}, 1.4, 2.6)));
  b.flat("wing_roof", -12, 12, 12, 23, h_wing, stucco({}, Vector3f(0.62f, 0.62f, 0.6f)));
  // Portico: stylobate, a row of columns, entablature and pediment.
  b.boxWalls("stylobate", -10.5f, 10.5f, -23.f, -12.f, 0.f, 1.f, stucco({}));
  b.flat("stylobate_top", -10.5f, 10.5f, -23.f, -12.f, 1.f, stucco({}));
  for (int i = 0; i < 8; ++i) {
    const float x = -8.75f + 2.5f * i;
    b.cylinder("column" + std::to_string(i), {x, -21.5f, 1.f}, 0.7f, 11.f, 24, stucco({}, white));
  }
  b.boxWalls("entablature", -10.5f, 10.5f, -23.f, -12.f, 12.f, 14.f, stucco({}));
  b.flat("entablature_bottom", -10.5f, 10.5f, -23.f, -12.f, 12.f, stucco({}), true);
  const float ped = 3.5f;
  b.wall("pediment_s", {-10.5f, -23.f, 14.f}, {10.5f, -23.f, 14.f}, 0.01f, ped, stucco({}));
  b.wall("pediment_n", {10.5f, -12.f, 14.f}, {-10.5f, -12.f, 14.f}, 0.01f, ped, stucco({}));
  b.slope("pediment_roof_w", {-10.5f, -12.f, 14.01f}, {-10.5f, -23.f, 14.01f},
          {0.f, -23.f, 14.01f + ped}, {0.f, -12.f, 14.01f + ped},
          stucco({}, Vector3f(0.62f, 0.62f, 0.6f)));
  b.slope("pediment_roof_e", {10.5f, -23.f, 14.01f}, {10.5f, -12.f, 14.01f},
          {0.f, -12.f, 14.01f + ped}, {0.f, -23.f, 14.01f + ped},
          stucco({}, Vector3f(0.62f, 0.62f, 0.6f)));
  // Drum, dome and lantern.
  {
    std::vector<Opening> drum_windows;
    const double circ = 2.0 * kPi * 8.0;
    for (int i = 0; i < 16; ++i) {
      Opening o;
      o.arched = true;
      o.w_m = 1.2;
      o.h_m = 3.0;
      o.x_m = (i + 0.5) * circ / 16 - 0.6;
      o.y_m = 1.5;
      drum_windows.push_back(o);
    }
    b.cylinder("drum", {0, 0, h_main}, 8.f, 6.f, segments, stucco(drum_windows));
    b.dome("dome", {0, 0, h_main + 6.f}, 8.f, 0.5 * kPi * 0.93, segments, segments / 4,
           stucco({}, Vector3f(0.82f, 0.84f, 0.83f)));
    b.cylinder("lantern", {0, 0, 27.7f}, 1.3f, 2.3f, 16, stucco({}));
    b.dome("lantern_cap", {0, 0, 30.f - 1.3f}, 1.3f, 0.5 * kPi, 16, 4, stucco({}));
  }
  b.finish();
  return true;
}

bool generateSmall(const GeneratorParams& given, Scene* scene, std::string* why) {
  Params p("small", given);
  const auto seed = static_cast<std::uint64_t>(p.get("seed", 1, 0, 1e9));
  const double texel = p.get("texel_m", 0.03, 0.005, 0.5);
  if (!p.ok(why)) return false;
  Builder b(scene, seed, texel);
  FacadeStyle style;
  auto masonry = [&](std::vector<Opening> openings) {
    return [&b, &style, openings, texel](float w, float h) {
      return internal::paintMasonry(w, h, texel, style, openings, b.nextSeed());
    };
  };
  // A 6 x 4 m house, 3 m walls, ridge (along x) at 5 m.
  Opening win;
  win.w_m = 1.0;
  win.h_m = 1.2;
  win.y_m = 0.8;
  win.arched = false;
  Opening w1 = win, w2 = win;
  w1.x_m = 1.0;
  w2.x_m = 4.0;
  Opening door;
  door.w_m = 1.0;
  door.h_m = 2.1;
  door.x_m = 1.5;
  door.y_m = 5.0 - 2.1;
  door.glass = false;
  door.arched = true;
  b.wall("house_south", {-3, -2, 0}, {3, -2, 0}, 3.f, 0.f, masonry({w1, w2}));
  b.wall("house_east", {3, -2, 0}, {3, 2, 0}, 3.f, 2.f, masonry({door}));
  b.wall("house_north", {3, 2, 0}, {-3, 2, 0}, 3.f, 0.f, masonry({w1, w2}));
  b.wall("house_west", {-3, 2, 0}, {-3, -2, 0}, 3.f, 2.f, masonry({}));
  auto tiles = [&](float w, float h) {
    return internal::paintRoofTiles(w, h, texel, Vector3f(0.55f, 0.28f, 0.19f), b.nextSeed());
  };
  b.slope("house_roof_s", {-3, -2, 3}, {3, -2, 3}, {3, 0, 5}, {-3, 0, 5}, tiles);
  b.slope("house_roof_n", {3, 2, 3}, {-3, 2, 3}, {-3, 0, 5}, {3, 0, 5}, tiles);
  b.finish();
  return true;
}

/// Default boxes and start pose for each generator (used when the YAML gives none).
void defaultsFor(const std::string& type, AlignedBox* bbox, common::Transform* T_W_B) {
  Eigen::Vector3d lo, hi, start;
  double yaw = 0.5 * kPi;  // facing north
  if (type == "church") {
    lo << -32, -28, 0;
    hi << 32, 28, 36;
    start << 4, -26, 2;
  } else if (type == "capitol") {
    lo << -38, -36, 0;
    hi << 38, 36, 36;
    start << 0, -34, 2;
  } else {
    lo << -8, -8, 0;
    hi << 8, 8, 7;
    start << 0, -6, 1.5;
  }
  bbox->min_W = lo;
  bbox->max_W = hi;
  *T_W_B = common::Transform::Identity();
  T_W_B->linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_W_B->translation() = start;
}

}  // namespace

std::vector<std::string> generatorNames() { return {"church", "capitol", "small"}; }

bool generateStructure(const std::string& type, const GeneratorParams& params, Scene* scene,
                       std::string* why) {
  std::string reason;
  bool ok = false;
  if (type == "church") {
    ok = generateChurch(params, scene, &reason);
  } else if (type == "capitol") {
    ok = generateCapitol(params, scene, &reason);
  } else if (type == "small") {
    ok = generateSmall(params, scene, &reason);
  } else {
    reason = "generator.type: unknown generator '" + type + "' (known: church, capitol, small)";
  }
  if (!ok) {
    if (why != nullptr) *why = reason;
    return false;
  }
  if (!scene->bounding_box_W.isValid(true)) {
    defaultsFor(type, &scene->bounding_box_W, &scene->T_W_B_start);
  }
  scene->updateTargetBox();
  return true;
}

bool makeProceduralScene(const std::string& type, const GeneratorParams& params, Scene* scene,
                         std::string* why) {
  *scene = Scene();
  scene->name = type;
  const bool small = type == "small";
  scene->ground.size_m = small ? 60.0 : 160.0;
  scene->ground.texture_tile_m = small ? 8.0 : 16.0;
  scene->ground.texture = static_cast<int>(scene->textures.size());
  scene->textures.push_back(Texture{
      "ground", internal::paintGround(scene->ground.texture_tile_m, small ? 0.03 : 0.02, 0.25, 7)});
  if (!generateStructure(type, params, scene, why)) return false;
  scene->meshes.push_back(internal::makeGroundMesh(scene->ground));
  return true;
}

}  // namespace sim
}  // namespace active_mvs
