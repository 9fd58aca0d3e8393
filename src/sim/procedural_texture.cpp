// Procedural textures: masonry, roof tiles, stucco, ground. Everything is drawn in a
// float RGB image (values ~[0, 1]) and converted to CV_8UC3 (RGB order) at the end.
// Noise octaves come from small Gaussian random grids upsampled with bicubic
// interpolation; the random numbers come from a cv::RNG seeded by the caller, so a
// texture is a pure function of its arguments.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "scene_internal.h"

namespace active_mvs {
namespace sim {
namespace internal {
namespace {

int texels(double metres, double texel_m) {
  return std::clamp(static_cast<int>(std::lround(metres / texel_m)), 4, kMaxTextureSide);
}

/// Smooth noise of about unit spread with feature size cell_px, w x h (CV_32F). With
/// periodic = true (w and h multiples of cell_px) the result tiles seamlessly.
cv::Mat smoothNoise(int w, int h, int cell_px, cv::RNG& rng, bool periodic = false) {
  cell_px = std::max(1, cell_px);
  const int gx = (w + cell_px - 1) / cell_px;
  const int gy = (h + cell_px - 1) / cell_px;
  cv::Mat grid(gy, gx, CV_32F);
  rng.fill(grid, cv::RNG::NORMAL, 0.0, 1.0);
  if (cell_px == 1) return grid(cv::Rect(0, 0, w, h)).clone();
  cv::Mat padded;
  cv::copyMakeBorder(grid, padded, 2, 2, 2, 2, periodic ? cv::BORDER_WRAP : cv::BORDER_REFLECT);
  cv::Mat up;
  cv::resize(padded, up, cv::Size((gx + 4) * cell_px, (gy + 4) * cell_px), 0, 0, cv::INTER_CUBIC);
  // Bicubic upsampling shrinks the spread; bring it back to about one.
  return up(cv::Rect(2 * cell_px, 2 * cell_px, w, h)) * 1.6;
}

/// Multiplies every channel of rgb (CV_32FC3) by the single-channel factor.
void modulate(cv::Mat* rgb, const cv::Mat& factor) {
  cv::Mat f3;
  cv::merge(std::vector<cv::Mat>{factor, factor, factor}, f3);
  cv::multiply(*rgb, f3, *rgb);
}

cv::Mat toRgb8(const cv::Mat& rgb_f) {
  cv::Mat out;
  rgb_f.convertTo(out, CV_8UC3, 255.0);
  return out;
}

cv::Vec3f vec(const Eigen::Vector3f& c) { return cv::Vec3f(c.x(), c.y(), c.z()); }

/// True if texel (px, py) (metres) lies inside the opening (rectangle with optional
/// semicircular top), grown by margin_m.
bool insideOpening(const Opening& o, double px, double py, double margin_m) {
  const double x0 = o.x_m - margin_m, x1 = o.x_m + o.w_m + margin_m;
  const double y0 = o.y_m - margin_m, y1 = o.y_m + o.h_m + margin_m;
  if (px < x0 || px > x1 || py < y0 || py > y1) return false;
  if (!o.arched) return true;
  const double r = 0.5 * (x1 - x0);
  const double cy = y0 + r;
  if (py >= cy) return true;
  const double dx = px - 0.5 * (x0 + x1);
  const double dy = py - cy;
  return dx * dx + dy * dy <= r * r;
}

/// Paints openings into rgb (CV_32FC3, texel_m per texel): a frame of lighter stone, then
/// leaded glass or a wooden door, with their own fine noise so that they stay matchable.
void paintOpenings(cv::Mat* rgb, double texel_x, double texel_y,
                   const std::vector<Opening>& openings, const Eigen::Vector3f& frame_rgb,
                   double detail, cv::RNG& rng) {
  for (const Opening& o : openings) {
    const double frame_m = 0.14;
    const int x0 = std::max(0, static_cast<int>((o.x_m - frame_m) / texel_x) - 1);
    const int x1 =
        std::min(rgb->cols - 1, static_cast<int>((o.x_m + o.w_m + frame_m) / texel_x) + 1);
    const int y0 = std::max(0, static_cast<int>((o.y_m - frame_m) / texel_y) - 1);
    const int y1 =
        std::min(rgb->rows - 1, static_cast<int>((o.y_m + o.h_m + frame_m) / texel_y) + 1);
    const float pane_shade = static_cast<float>(rng.uniform(0.8, 1.2));
    for (int y = y0; y <= y1; ++y) {
      cv::Vec3f* row = rgb->ptr<cv::Vec3f>(y);
      for (int x = x0; x <= x1; ++x) {
        const double px = (x + 0.5) * texel_x;
        const double py = (y + 0.5) * texel_y;
        if (!insideOpening(o, px, py, frame_m)) continue;
        const float grain = static_cast<float>(1.0 + detail * rng.gaussian(1.0));
        if (!insideOpening(o, px, py, 0.0)) {
          row[x] = vec(frame_rgb) * (1.08f * grain);
          continue;
        }
        const double lx = px - o.x_m;
        const double ly = py - o.y_m;
        if (o.glass) {
          // Diamond lattice of lead cames, 0.28 m period, over dark glass.
          const double a = std::fmod(std::fabs(lx + ly), 0.28);
          const double b = std::fmod(std::fabs(lx - ly + 100.0), 0.28);
          const bool lead = a < 0.02 || b < 0.02;
          const cv::Vec3f glass(0.16f, 0.19f, 0.25f);
          row[x] = lead ? cv::Vec3f(0.07f, 0.07f, 0.07f) * grain : glass * (pane_shade * grain);
        } else {
          // Planked door / louvres.
          const double plank = std::fmod(lx, 0.16);
          const float s = plank < 0.015 ? 0.5f : 1.0f;
          row[x] = cv::Vec3f(0.36f, 0.23f, 0.13f) * (s * grain);
        }
      }
    }
  }
}

}  // namespace

cv::Mat paintMasonry(double w_m, double h_m, double texel_m, const FacadeStyle& style,
                     const std::vector<Opening>& openings, std::uint64_t seed) {
  const int W = texels(w_m, texel_m);
  const int H = texels(h_m, texel_m);
  const double tx = w_m / W;
  const double ty = h_m / H;
  cv::RNG rng(seed);
  cv::Mat rgb(H, W, CV_32FC3);
  const cv::Vec3f stone = vec(style.stone_rgb);
  const cv::Vec3f mortar = stone * 0.55f;
  // Stone courses of random height; blocks of random length with a random offset.
  double y_m = 0.0;
  while (y_m < h_m) {
    const double course = rng.uniform(style.course_min_m, style.course_max_m);
    const int ya = static_cast<int>(y_m / ty);
    const int yb = std::min(H, static_cast<int>((y_m + course) / ty));
    const int mortar_rows = std::max(1, static_cast<int>(std::lround(style.mortar_m / ty)));
    double x_m = -rng.uniform(0.0, style.block_max_m);
    while (x_m < w_m) {
      const double len = rng.uniform(style.block_min_m, style.block_max_m);
      const int xa = std::max(0, static_cast<int>(x_m / tx));
      const int xb = std::min(W, static_cast<int>((x_m + len) / tx));
      const int mortar_cols = std::max(1, static_cast<int>(std::lround(style.mortar_m / tx)));
      const float b = static_cast<float>(
          std::clamp(1.0 + style.block_contrast * rng.gaussian(1.0), 0.55, 1.45));
      const cv::Vec3f tint(static_cast<float>(1.0 + 0.025 * rng.gaussian(1.0)),
                           static_cast<float>(1.0 + 0.02 * rng.gaussian(1.0)),
                           static_cast<float>(1.0 + 0.03 * rng.gaussian(1.0)));
      // Each block gets a slight brightness ramp (a tooled face catching the light).
      const float ramp = static_cast<float>(0.08 * rng.gaussian(1.0));
      for (int y = ya; y < yb; ++y) {
        cv::Vec3f* row = rgb.ptr<cv::Vec3f>(y);
        const bool mortar_row = y >= yb - mortar_rows;
        for (int x = xa; x < xb; ++x) {
          if (mortar_row || x >= xb - mortar_cols) {
            row[x] = mortar;
          } else {
            const float r =
                1.0f + ramp * (static_cast<float>(x - xa) / std::max(1, xb - xa) - 0.5f);
            const cv::Vec3f c = stone * (b * r);
            row[x] = cv::Vec3f(c[0] * tint[0], c[1] * tint[1], c[2] * tint[2]);
          }
        }
      }
      x_m += len;
    }
    y_m += course;
  }
  // Texel-scale grain, a few-texel octave, and large weathering stains.
  cv::Mat factor = smoothNoise(W, H, 1, rng) * (0.6 * style.fine_contrast);
  factor += smoothNoise(W, H, 4, rng) * (0.6 * style.fine_contrast);
  factor += smoothNoise(W, H, std::max(2, static_cast<int>(0.6 / tx)), rng) *
            (0.5 * style.stain_contrast);
  // Vertical streaks: noise stretched along the rows.
  cv::Mat streak_small(std::max(2, H / 40), std::max(2, W / 6), CV_32F);
  rng.fill(streak_small, cv::RNG::NORMAL, 0.0, 1.0);
  cv::Mat streaks;
  cv::resize(streak_small, streaks, cv::Size(W, H), 0, 0, cv::INTER_CUBIC);
  factor += streaks * (0.5 * style.stain_contrast);
  factor += 1.0;
  modulate(&rgb, factor);
  paintOpenings(&rgb, tx, ty, openings, style.stone_rgb, 0.6 * style.fine_contrast, rng);
  return toRgb8(rgb);
}

cv::Mat paintRoofTiles(double w_m, double h_m, double texel_m, const Eigen::Vector3f& rgb_base,
                       std::uint64_t seed) {
  const int W = texels(w_m, texel_m);
  const int H = texels(h_m, texel_m);
  const double tx = w_m / W;
  const double ty = h_m / H;
  cv::RNG rng(seed);
  cv::Mat rgb(H, W, CV_32FC3);
  const double row_m = 0.2;
  const double tile_m = 0.27;
  const cv::Vec3f base = vec(rgb_base);
  for (int y = 0; y < H; ++y) {
    cv::Vec3f* row = rgb.ptr<cv::Vec3f>(y);
    const double py = (y + 0.5) * ty;
    const int r = static_cast<int>(py / row_m);
    const double fy = py / row_m - r;  // 0 at the top of a row, 1 at its lower edge
    const double offset = (r % 2) * 0.5 * tile_m;
    for (int x = 0; x < W; ++x) {
      const double px = (x + 0.5) * tx + offset;
      const int c = static_cast<int>(px / tile_m);
      const double fx = px / tile_m - c;
      // A per-tile shade from a hash of (row, column): no storage, no repetition.
      std::uint64_t hsh = seed * 0x9E3779B97F4A7C15ull ^ (static_cast<std::uint64_t>(r) << 32) ^
                          static_cast<std::uint64_t>(c);
      hsh ^= hsh >> 33;
      hsh *= 0xff51afd7ed558ccdull;
      hsh ^= hsh >> 33;
      const float shade = 0.75f + 0.5f * static_cast<float>((hsh & 0xffff) / 65535.0);
      float s = shade * static_cast<float>(0.8 + 0.3 * fy);  // darker under the row above
      if (fx < 0.04 || fx > 0.96) s *= 0.6f;                 // gap between tiles
      if (fy > 0.93) s *= 0.45f;                             // shadow line of the overlap
      row[x] = base * s;
    }
  }
  cv::Mat factor = smoothNoise(W, H, 1, rng) * 0.06 + smoothNoise(W, H, 3, rng) * 0.05 +
                   smoothNoise(W, H, std::max(2, static_cast<int>(1.5 / tx)), rng) * 0.08;
  factor += 1.0;
  modulate(&rgb, factor);
  return toRgb8(rgb);
}

cv::Mat paintStucco(double w_m, double h_m, double texel_m, const Eigen::Vector3f& rgb_base,
                    double contrast, const std::vector<Opening>& openings, std::uint64_t seed) {
  const int W = texels(w_m, texel_m);
  const int H = texels(h_m, texel_m);
  const double tx = w_m / W;
  const double ty = h_m / H;
  cv::RNG rng(seed);
  cv::Mat rgb(H, W, CV_32FC3, cv::Scalar(rgb_base.x(), rgb_base.y(), rgb_base.z()));
  cv::Mat factor = smoothNoise(W, H, std::max(2, static_cast<int>(2.0 / tx)), rng) * contrast +
                   smoothNoise(W, H, 2, rng) * (0.3 * contrast);
  factor += 1.0;
  modulate(&rgb, factor);
  // Plain dark windows with a flat light frame: a few strong edges, uniform inside.
  for (const Opening& o : openings) {
    const double frame_m = 0.18;
    const int x0 = std::max(0, static_cast<int>((o.x_m - frame_m) / tx));
    const int x1 = std::min(W - 1, static_cast<int>((o.x_m + o.w_m + frame_m) / tx));
    const int y0 = std::max(0, static_cast<int>((o.y_m - frame_m) / ty));
    const int y1 = std::min(H - 1, static_cast<int>((o.y_m + o.h_m + frame_m) / ty));
    for (int y = y0; y <= y1; ++y) {
      cv::Vec3f* row = rgb.ptr<cv::Vec3f>(y);
      for (int x = x0; x <= x1; ++x) {
        const double px = (x + 0.5) * tx;
        const double py = (y + 0.5) * ty;
        if (!insideOpening(o, px, py, frame_m)) continue;
        row[x] =
            insideOpening(o, px, py, 0.0) ? cv::Vec3f(0.22f, 0.24f, 0.27f) : vec(rgb_base) * 1.04f;
      }
    }
  }
  return toRgb8(rgb);
}

cv::Mat paintGround(double tile_m, double texel_m, double contrast, std::uint64_t seed) {
  // Side: a multiple of 64 so every octave tiles seamlessly.
  const int n =
      std::clamp(static_cast<int>(std::lround(tile_m / texel_m / 64.0)) * 64, 64, kMaxTextureSide);
  cv::RNG rng(seed);
  const cv::Vec3f grass(0.30f, 0.40f, 0.18f);
  const cv::Vec3f dirt(0.47f, 0.41f, 0.31f);
  cv::Mat mix =
      smoothNoise(n, n, n / 8, rng, true) * 0.5 + smoothNoise(n, n, n / 32, rng, true) * 0.3;
  cv::Mat rgb(n, n, CV_32FC3);
  for (int y = 0; y < n; ++y) {
    const float* m = mix.ptr<float>(y);
    cv::Vec3f* row = rgb.ptr<cv::Vec3f>(y);
    for (int x = 0; x < n; ++x) {
      const float a = std::clamp(0.5f + m[x], 0.0f, 1.0f);
      row[x] = grass * (1.0f - a) + dirt * a;
    }
  }
  cv::Mat factor = smoothNoise(n, n, 1, rng, true) * (0.8 * contrast) +
                   smoothNoise(n, n, 4, rng, true) * (0.6 * contrast) +
                   smoothNoise(n, n, 16, rng, true) * (0.4 * contrast);
  factor += 1.0;
  modulate(&rgb, factor);
  return toRgb8(rgb);
}

}  // namespace internal
}  // namespace sim
}  // namespace active_mvs
