#include "active_mvs/planning/circular_planner.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace planning {

bool CircularPlanner::Config::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(margin_m >= 0.0 && std::isfinite(margin_m)))
    err << "margin_m must be >= 0";
  else if (height_fractions.empty())
    err << "height_fractions must not be empty";
  else if (!std::all_of(height_fractions.begin(), height_fractions.end(),
                        [](double f) { return f > 0.0 && f < 1.0; }))
    err << "height_fractions must be in (0, 1)";
  else if (!(spacing_m > 0.05 && std::isfinite(spacing_m)))
    err << "spacing_m must be > 0.05";
  else if (!(squareness >= 2.0 && squareness <= 16.0))
    err << "squareness must be in [2, 16]";
  else if (!(min_radius_m > 0.0 && std::isfinite(min_radius_m)))
    err << "min_radius_m must be > 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

double CircularPlanner::pathLength(const std::vector<ViewPose>& path) {
  return planning::pathLength(path);
}

bool CircularPlanner::plan(const Eigen::AlignedBox3d& box_W, const Eigen::Vector3d& p_start_W,
                           std::vector<ViewPose>* path, std::string* why) const {
  auto fail = [&](const std::string& msg) {
    if (why != nullptr) *why = msg;
    return false;
  };
  std::string reason;
  if (!config_.isValid(&reason)) return fail("circular planner: " + reason);
  if (box_W.isEmpty() || !box_W.min().allFinite() || !box_W.max().allFinite())
    return fail("circular planner: the exploration box is empty or not finite");
  if (!p_start_W.allFinite()) return fail("circular planner: the start is not finite");
  const Eigen::Vector3d centre = box_W.center();
  const double a = 0.5 * box_W.sizes().x() - config_.margin_m;
  const double b = 0.5 * box_W.sizes().y() - config_.margin_m;
  if (a < config_.min_radius_m || b < config_.min_radius_m) {
    std::ostringstream m;
    m << "circular planner: the box (" << box_W.sizes().transpose() << " m) less the margin "
      << config_.margin_m << " m leaves semi-axes " << a << " x " << b << " m (< "
      << config_.min_radius_m << ")";
    return fail(m.str());
  }
  std::vector<double> fractions = config_.height_fractions;
  std::sort(fractions.begin(), fractions.end());
  // The ring: the superellipse |x/a|^p + |y/b|^p = 1 (p = 2: an ellipse; larger p hugs a
  // rectangular footprint), densely sampled, then resampled by arc length.
  const int dense = 4096;
  const double e = 2.0 / config_.squareness;
  std::vector<Eigen::Vector2d> ring(dense);
  for (int i = 0; i < dense; ++i) {
    const double t = 2.0 * M_PI * i / dense;
    const double c = std::cos(t), s = std::sin(t);
    ring[i] = Eigen::Vector2d(centre.x() + a * std::copysign(std::pow(std::abs(c), e), c),
                              centre.y() + b * std::copysign(std::pow(std::abs(s), e), s));
  }
  double perimeter = 0.0;
  for (int i = 0; i < dense; ++i) perimeter += (ring[(i + 1) % dense] - ring[i]).norm();
  const int n = std::max(8, static_cast<int>(std::ceil(perimeter / config_.spacing_m)));
  const double step = perimeter / n;

  auto yawToCentre = [&](const Eigen::Vector3d& p) {
    return std::atan2(centre.y() - p.y(), centre.x() - p.x());
  };
  path->clear();
  path->push_back({p_start_W, yawToCentre(p_start_W)});
  Eigen::Vector3d previous = p_start_W;
  for (double f : fractions) {
    const double z = box_W.min().z() + f * box_W.sizes().z();
    // Once around counter-clockwise from the ring point nearest the previous position.
    int first = 0;
    for (int i = 1; i < dense; ++i) {
      if ((ring[i] - previous.head<2>()).squaredNorm() <
          (ring[first] - previous.head<2>()).squaredNorm())
        first = i;
    }
    // Waypoints every `step` of arc length, interpolated inside the dense segments.
    auto emit = [&](const Eigen::Vector2d& q) {
      const Eigen::Vector3d p(q.x(), q.y(), z);
      path->push_back({p, yawToCentre(p)});
    };
    emit(ring[first]);
    double travelled = 0.0, next = step;
    for (int k = 1; k <= dense; ++k) {
      const Eigen::Vector2d& q0 = ring[(first + k - 1) % dense];
      const Eigen::Vector2d& q1 = ring[(first + k) % dense];
      const double len = (q1 - q0).norm();
      while (len > 0.0 && travelled + len >= next - 1e-9 && next < perimeter - 0.5 * step) {
        emit(q0 + (q1 - q0) * ((next - travelled) / len));
        next += step;
      }
      travelled += len;
    }
    emit(ring[first]);  // closed: back where the ring began
    previous = path->back().p_W;
  }
  return true;
}

}  // namespace planning
}  // namespace active_mvs
