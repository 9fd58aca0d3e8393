#include "active_mvs/planning/view_sampling.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "active_mvs/common/validation.h"
#include "active_mvs/planning/rng.h"

namespace active_mvs {
namespace planning {

bool ViewCamera::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!camera.isValid(&sub))
    err << "camera: " << sub;
  else if (!(std::abs(pitch_down_rad) < M_PI / 2))
    err << "pitch_down must be in (-90, 90) degrees";
  else if (!(range_m > 0.0 && std::isfinite(range_m)))
    err << "range_m must be > 0";
  else if (!(border_px >= 0.0 && 2 * border_px < std::min(camera.width(), camera.height())))
    err << "border_px must be >= 0 and leave an image";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

common::Transform ViewCamera::cameraPose(const ViewPose& q) const {
  common::Transform T_W_C = common::Transform::Identity();
  const Eigen::Matrix3d R_W_B =
      Eigen::AngleAxisd(q.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T_W_C.linear() = R_W_B * common::R_body_optical(pitch_down_rad);
  T_W_C.translation() = q.p_W;
  return T_W_C;
}

bool ViewCamera::inFrustum(const ViewPose& q, const Eigen::Vector3d& p_W) const {
  return inFrustum(cameraPose(q).inverse(Eigen::Isometry), p_W, border_px);
}

bool ViewCamera::inFrustum(const common::Transform& T_C_W, const Eigen::Vector3d& p_W,
                           double border) const {
  const Eigen::Vector3d p_C = T_C_W * p_W;
  if (!(p_C.z() > 0.0) || p_C.norm() > range_m) return false;
  Eigen::Vector2d uv;
  return camera.projectToImage(p_C, &uv, border);
}

bool Clearance::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(radius_m > 0.0 && radius_m < 10.0))
    err << "radius_m must be in (0, 10)";
  else if (!(min_altitude_m >= 0.0 && std::isfinite(min_altitude_m)))
    err << "min_altitude_m must be >= 0";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

bool Clearance::isFree(const volumetric::VolumetricMap& map, const Eigen::Vector3d& p_W) const {
  if (!p_W.allFinite()) return false;
  const volumetric::BoundingBox& box = map.config().bbox;
  const Eigen::Vector3d lo(box.min_W.x() + radius_m, box.min_W.y() + radius_m,
                           box.min_W.z() + std::max(radius_m, min_altitude_m));
  const Eigen::Vector3d hi = box.max_W - Eigen::Vector3d::Constant(radius_m);
  if ((p_W.array() < lo.array()).any() || (p_W.array() > hi.array()).any()) return false;
  return !map.isSphereInCollision(p_W, radius_m, /*unknown_is_occupied=*/true);
}

std::size_t countSeen(const volumetric::VolumetricMap& map, const ViewCamera& camera,
                      const ViewPose& q, const std::vector<Eigen::Vector3d>& points_W) {
  const common::Transform T_C_W = camera.cameraPose(q).inverse(Eigen::Isometry);
  std::size_t seen = 0;
  for (const Eigen::Vector3d& p_W : points_W) {
    if (!camera.inFrustum(T_C_W, p_W, camera.border_px)) continue;
    if (map.isSegmentFree(q.p_W, p_W, /*unknown_blocks=*/true)) ++seen;
  }
  return seen;
}

std::vector<Eigen::Vector3d> subsample(const std::vector<Eigen::Vector3d>& points,
                                       std::size_t max_count) {
  if (points.size() <= max_count) return points;
  std::vector<Eigen::Vector3d> out;
  out.reserve(max_count);
  const double step = static_cast<double>(points.size()) / static_cast<double>(max_count);
  for (std::size_t i = 0; i < max_count; ++i)
    out.push_back(points[static_cast<std::size_t>(std::floor((i + 0.5) * step))]);
  return out;
}

bool ViewSampler::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (!camera.isValid(&sub))
    err << "camera/" << sub;
  else if (!clearance.isValid(&sub))
    err << "clearance/" << sub;
  else if (!(min_distance_m > 0.0 && max_distance_m >= min_distance_m &&
             std::isfinite(max_distance_m)))
    err << "distances must satisfy 0 < min_distance_m <= max_distance_m";
  else if (!(near_distance_m > 0.0 && std::isfinite(near_distance_m)))
    err << "near_distance_m must be > 0 (>= min_distance_m: no nearer views)";
  else if (!(height_spread_m >= 0.0 && std::isfinite(height_spread_m)))
    err << "height_spread_m must be >= 0";
  else if (!(look_down_min_rad >= 0.0 && look_down_min_rad < M_PI / 2))
    err << "look_down_min must be in [0, 90) degrees";
  else if (!(cone_half_angle_rad > 0.0 && cone_half_angle_rad <= M_PI))
    err << "cone_half_angle must be in (0, 180] degrees";
  else if (!(cone_share >= 0.0 && cone_share <= 1.0))
    err << "cone_share must be in [0, 1]";
  else if (candidates_per_cluster < 1 || candidates_per_cluster > 10000)
    err << "candidates_per_cluster must be in [1, 10000]";
  else if (!(min_seen_fraction >= 0.0 && min_seen_fraction < 1.0))
    err << "min_seen_fraction must be in [0, 1)";
  else if (max_views_per_cluster < 1)
    err << "max_views_per_cluster must be >= 1";
  else if (max_checked_voxels < 1)
    err << "max_checked_voxels must be >= 1";
  if (err.tellp() == 0) return true;
  return common::invalid(why, err.str());
}

std::vector<ClusterView> ViewSampler::sample(const volumetric::VolumetricMap& map,
                                             const volumetric::FrontierCluster& cluster,
                                             std::uint64_t seed, SamplingStats* stats,
                                             const std::vector<Eigen::Vector3d>* gain_points_W,
                                             bool nearer) const {
  std::vector<ClusterView> views;
  SamplingStats local;
  if (cluster.voxels_W.empty() || !cluster.centroid_W.allFinite()) return views;
  const std::vector<Eigen::Vector3d> checked =
      subsample(cluster.voxels_W, static_cast<std::size_t>(config_.max_checked_voxels));
  // The horizontal direction to look from: against the normal (the normal points from the
  // known free side into the unknown). A vertical or zero normal gives no preference.
  const Eigen::Vector2d n_xy = cluster.normal_W.head<2>();
  const bool has_side = n_xy.norm() > 0.2;
  const double back_yaw = has_side ? std::atan2(-n_xy.y(), -n_xy.x()) : 0.0;
  // Seen from above (Config::look_down_min_rad): the elevation band of the view over it.
  const ViewCamera& cam = config_.camera;
  const double half_vfov = std::atan(0.5 * cam.camera.height() / cam.camera.fy());
  const double look_down_max = cam.pitch_down_rad + 0.8 * half_vfov;
  const bool from_above = config_.look_down_min_rad > 0.0 && cluster.normal_W.z() < -0.5 &&
                          look_down_max > config_.look_down_min_rad;
  const double tan_lo = std::tan(config_.look_down_min_rad);
  const double tan_hi = std::tan(look_down_max);
  Rng rng(seed);
  const double r_min = nearer ? config_.near_distance_m : config_.min_distance_m;
  const double r_max = nearer ? config_.min_distance_m : config_.max_distance_m;
  for (int k = 0; k < config_.candidates_per_cluster; ++k) {
    double azimuth;
    if (has_side && rng.uniform() < config_.cone_share)
      azimuth = back_yaw + (2.0 * rng.uniform() - 1.0) * config_.cone_half_angle_rad;
    else
      azimuth = 2.0 * M_PI * rng.uniform();
    // Uniform in the annulus's area.
    const double r2_min = r_min * r_min;
    const double r2_max = r_max * r_max;
    const double r = std::sqrt(r2_min + rng.uniform() * (r2_max - r2_min));
    const double dz = from_above ? r * (tan_lo + rng.uniform() * (tan_hi - tan_lo))
                                 : (2.0 * rng.uniform() - 1.0) * config_.height_spread_m;
    ClusterView v;
    v.q.p_W =
        cluster.centroid_W + Eigen::Vector3d(r * std::cos(azimuth), r * std::sin(azimuth), dz);
    v.q.yaw_rad = yawToward(v.q.p_W, cluster.centroid_W, azimuth + M_PI);
    ++local.candidates;
    if (!config_.clearance.isFree(map, v.q.p_W)) {
      ++local.not_free;
      continue;
    }
    const std::size_t seen = countSeen(map, config_.camera, v.q, checked);
    v.seen_fraction = static_cast<double>(seen) / static_cast<double>(checked.size());
    if (v.seen_fraction <= config_.min_seen_fraction) {
      ++local.too_little_seen;
      continue;
    }
    if (gain_points_W != nullptr) v.gain = countSeen(map, config_.camera, v.q, *gain_points_W);
    views.push_back(v);
  }
  std::stable_sort(views.begin(), views.end(), [](const ClusterView& a, const ClusterView& b) {
    if (a.gain != b.gain) return a.gain > b.gain;
    return a.seen_fraction > b.seen_fraction;
  });
  if (views.size() > static_cast<std::size_t>(config_.max_views_per_cluster))
    views.resize(static_cast<std::size_t>(config_.max_views_per_cluster));
  if (stats != nullptr) *stats += local;
  return views;
}

}  // namespace planning
}  // namespace active_mvs
