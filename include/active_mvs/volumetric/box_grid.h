/// \file
/// Index arithmetic of a dense 3-D grid over a box of integer keys (the volumetric map's
/// state grid over the exploration box, and the coarse grid of its re-initialisation): the
/// keys min..max inclusive, stored x fastest, then y, then z.
#pragma once

#include <algorithm>
#include <cstddef>

#include <Eigen/Core>

namespace active_mvs {
namespace volumetric {

class BoxGrid {
 public:
  using Key = Eigen::Vector3i;

  BoxGrid() = default;
  /// The keys lo..hi inclusive; hi is raised to lo where it is below (at least one cell).
  BoxGrid(const Key& lo, const Key& hi) : min_(lo), max_(hi.cwiseMax(lo)) {
    dims_ = max_ - min_ + Key::Ones();
    stride_y_ = static_cast<std::size_t>(dims_.x());
    stride_z_ = stride_y_ * static_cast<std::size_t>(dims_.y());
  }

  const Key& min() const { return min_; }
  const Key& max() const { return max_; }
  const Key& dims() const { return dims_; }
  std::size_t size() const { return stride_z_ * static_cast<std::size_t>(dims_.z()); }

  bool contains(const Key& k) const {
    return (k.array() >= min_.array()).all() && (k.array() <= max_.array()).all();
  }
  /// The cell of k; k must be inside (contains).
  std::size_t index(const Key& k) const {
    return static_cast<std::size_t>(k.x() - min_.x()) +
           stride_y_ * static_cast<std::size_t>(k.y() - min_.y()) +
           stride_z_ * static_cast<std::size_t>(k.z() - min_.z());
  }
  /// The key of cell i < size().
  Key key(std::size_t i) const {
    const std::size_t yz = i / stride_y_;
    return Key(static_cast<int>(i % stride_y_), static_cast<int>(yz % dims_.y()),
               static_cast<int>(yz / dims_.y())) +
           min_;
  }
  /// Calls f(j, axis, sign) for the cells j of the up to 6 face neighbours of cell i (key k)
  /// in the grid, j at k + sign * e_axis (axis 0, 1, 2 for x, y, z; sign -1 or +1), in the
  /// order -x, +x, -y, +y, -z, +z.
  template <class F>
  void forEachFaceNeighbourStep(std::size_t i, const Key& k, F&& f) const {
    if (k.x() > min_.x()) f(i - 1, 0, -1);
    if (k.x() < max_.x()) f(i + 1, 0, 1);
    if (k.y() > min_.y()) f(i - stride_y_, 1, -1);
    if (k.y() < max_.y()) f(i + stride_y_, 1, 1);
    if (k.z() > min_.z()) f(i - stride_z_, 2, -1);
    if (k.z() < max_.z()) f(i + stride_z_, 2, 1);
  }
  /// Calls f(j) for the cells j of the up to 6 face neighbours of cell i (key k) in the grid.
  template <class F>
  void forEachFaceNeighbour(std::size_t i, const Key& k, F&& f) const {
    forEachFaceNeighbourStep(i, k, [&](std::size_t j, int, int) { f(j); });
  }
  /// True if pred(j) holds for a face neighbour j of cell i (key k) in the grid (stops at
  /// the first).
  template <class Pred>
  bool anyFaceNeighbour(std::size_t i, const Key& k, Pred&& pred) const {
    return (k.x() > min_.x() && pred(i - 1)) || (k.x() < max_.x() && pred(i + 1)) ||
           (k.y() > min_.y() && pred(i - stride_y_)) || (k.y() < max_.y() && pred(i + stride_y_)) ||
           (k.z() > min_.z() && pred(i - stride_z_)) || (k.z() < max_.z() && pred(i + stride_z_));
  }

 private:
  Key min_ = Key::Zero(), max_ = Key::Zero(), dims_ = Key::Ones();
  std::size_t stride_y_ = 1, stride_z_ = 1;
};

}  // namespace volumetric
}  // namespace active_mvs
