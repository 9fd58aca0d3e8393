/// \file
/// The paper's "Circular" baseline (PAPER.md section VI, Table I): rings around the
/// structure at a few heights, the camera looking at the centre. An ellipse inscribed in
/// the exploration box (less a margin) per ring, flown once around from the point nearest
/// the vehicle, climbing from ring to ring. (Ring: a superellipse, see Config::squareness.)
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "active_mvs/planning/view_pose.h"

namespace active_mvs {
namespace planning {

class CircularPlanner {
 public:
  struct Config {
    double margin_m = 4.0;  ///< rings keep this far inside the box sides
    /// Ring heights as fractions of the box height (from its floor); sorted on use.
    std::vector<double> height_fractions{0.25, 0.6};
    /// Exponent p of the ring |x/a|^p + |y/b|^p = 1: 2 is the ellipse inscribed in the box
    /// less the margin; 4 keeps more clearance at the corners of a rectangular structure.
    double squareness = 4.0;
    double spacing_m = 2.0;     ///< distance between consecutive waypoints along a ring
    double min_radius_m = 2.0;  ///< refuse boxes that leave less than this
    bool isValid(std::string* why = nullptr) const;
  };

  explicit CircularPlanner(const Config& config) : config_(config) {}

  /// Waypoints from p_start_W through every ring (each flown once around, starting at the
  /// ring point nearest the previous position), yaw toward the box centre on the rings.
  /// False (and why) for an invalid config, an empty or too small box, or a non-finite start.
  bool plan(const Eigen::AlignedBox3d& box_W, const Eigen::Vector3d& p_start_W,
            std::vector<ViewPose>* path, std::string* why) const;

  /// Length of the polyline through the path's positions, m.
  static double pathLength(const std::vector<ViewPose>& path);

 private:
  Config config_;
};

}  // namespace planning
}  // namespace active_mvs
