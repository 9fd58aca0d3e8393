#include "segment_occlusion.h"

#include <btBulletCollisionCommon.h>
#include <BulletCollision/NarrowPhaseCollision/btRaycastCallback.h>

namespace active_mvs {
namespace sim {
namespace internal {

struct SegmentOcclusion::Bvh {
  std::vector<btScalar> vertices;
  std::vector<int> indices;
  std::unique_ptr<btTriangleIndexVertexArray> array;
  std::unique_ptr<btBvhTriangleMeshShape> shape;
};

namespace {

/// Records whether any triangle is crossed; Bullet reports hits in (0, 1) of the segment.
class AnyHit : public btTriangleRaycastCallback {
 public:
  AnyHit(const btVector3& from, const btVector3& to) : btTriangleRaycastCallback(from, to) {}
  btScalar reportHit(const btVector3& /*normal*/, btScalar fraction, int /*part*/,
                     int /*triangle*/) override {
    hit = true;
    return fraction;  // keeps the closest; any hit is enough for the caller
  }
  bool hit = false;
};

}  // namespace

SegmentOcclusion::SegmentOcclusion(const Scene& scene, const std::vector<MeshRole>& roles)
    : bvh_(new Bvh) {
  const TriangleSoup soup = mergeMeshes(scene, roles);
  if (soup.indices.size() < 3) return;
  bvh_->vertices.reserve(soup.positions_W.size() * 3);
  for (const Eigen::Vector3f& p : soup.positions_W)
    bvh_->vertices.insert(bvh_->vertices.end(), {p.x(), p.y(), p.z()});
  bvh_->indices.assign(soup.indices.begin(), soup.indices.end());
  bvh_->array.reset(new btTriangleIndexVertexArray(
      static_cast<int>(bvh_->indices.size() / 3), bvh_->indices.data(), 3 * sizeof(int),
      static_cast<int>(soup.positions_W.size()), bvh_->vertices.data(), 3 * sizeof(btScalar)));
  bvh_->shape.reset(new btBvhTriangleMeshShape(bvh_->array.get(), true));
}

SegmentOcclusion::~SegmentOcclusion() = default;

std::size_t SegmentOcclusion::triangleCount() const { return bvh_->indices.size() / 3; }

bool SegmentOcclusion::clear(const Eigen::Vector3d& a, const Eigen::Vector3d& b) const {
  if (!bvh_->shape) return true;
  const btVector3 from(a.x(), a.y(), a.z()), to(b.x(), b.y(), b.z());
  AnyHit hit(from, to);
  bvh_->shape->performRaycast(&hit, from, to);
  return !hit.hit;
}

}  // namespace internal
}  // namespace sim
}  // namespace active_mvs
