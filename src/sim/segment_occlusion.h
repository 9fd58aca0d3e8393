// Exact line-of-sight tests against a scene's triangles (internal to the sim module; Bullet
// stays inside segment_occlusion.cpp).
#pragma once

#include <memory>

#include <Eigen/Core>

#include "active_mvs/sim/scene.h"

namespace active_mvs {
namespace sim {
namespace internal {

/// The triangles of a scene in a bounding-volume hierarchy (Bullet's), for asking whether a
/// segment crosses any of them. Both faces of a triangle block.
class SegmentOcclusion {
 public:
  /// The triangles of the meshes whose role is in `roles`.
  SegmentOcclusion(const Scene& scene, const std::vector<MeshRole>& roles);
  ~SegmentOcclusion();
  SegmentOcclusion(const SegmentOcclusion&) = delete;
  SegmentOcclusion& operator=(const SegmentOcclusion&) = delete;

  /// True if the open segment from a to b crosses no triangle (always true without
  /// triangles).
  bool clear(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const;
  std::size_t triangleCount() const;

 private:
  struct Bvh;
  std::unique_ptr<Bvh> bvh_;
};

}  // namespace internal
}  // namespace sim
}  // namespace active_mvs
