// Unit tests of the volumetric map's grid index arithmetic (BoxGrid).
#include <algorithm>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/volumetric/box_grid.h"

namespace active_mvs {
namespace volumetric {
namespace {

using Key = BoxGrid::Key;

TEST(BoxGrid, IndicesRunXFastestAndRoundTrip) {
  const BoxGrid g(Key(10, -3, 32768), Key(13, -1, 32769));  // 4 x 3 x 2 keys
  EXPECT_EQ(g.dims(), Key(4, 3, 2));
  ASSERT_EQ(g.size(), 24u);
  std::size_t expected = 0;
  for (int z = 32768; z <= 32769; ++z) {
    for (int y = -3; y <= -1; ++y) {
      for (int x = 10; x <= 13; ++x, ++expected) {
        const Key k(x, y, z);
        ASSERT_TRUE(g.contains(k));
        EXPECT_EQ(g.index(k), expected);
        EXPECT_EQ(g.key(expected), k);
      }
    }
  }
  EXPECT_FALSE(g.contains(Key(9, -3, 32768)));
  EXPECT_FALSE(g.contains(Key(13, 0, 32769)));
  EXPECT_FALSE(g.contains(Key(10, -3, 32770)));
}

TEST(BoxGrid, FaceNeighboursStayInsideTheGrid) {
  const BoxGrid g(Key(0, 0, 0), Key(2, 2, 2));
  // Every cell: its neighbours are exactly the in-grid keys one step along an axis.
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Key k = g.key(i);
    std::set<std::size_t> got;
    g.forEachFaceNeighbour(i, k, [&](std::size_t j) { got.insert(j); });
    std::set<std::size_t> want;
    for (int axis = 0; axis < 3; ++axis) {
      for (int step = -1; step <= 1; step += 2) {
        Key n = k;
        n[axis] += step;
        if (g.contains(n)) want.insert(g.index(n));
      }
    }
    EXPECT_EQ(got, want) << "cell " << k.transpose();
  }
  // The centre has 6, a corner 3.
  int centre = 0, corner = 0;
  g.forEachFaceNeighbour(g.index(Key(1, 1, 1)), Key(1, 1, 1), [&](std::size_t) { ++centre; });
  g.forEachFaceNeighbour(0, Key(0, 0, 0), [&](std::size_t) { ++corner; });
  EXPECT_EQ(centre, 6);
  EXPECT_EQ(corner, 3);
  // anyFaceNeighbour: true only if a neighbour satisfies the predicate, and stops there.
  const std::size_t top = g.index(Key(1, 1, 2));
  int calls = 0;
  EXPECT_TRUE(g.anyFaceNeighbour(g.index(Key(1, 1, 1)), Key(1, 1, 1), [&](std::size_t j) {
    ++calls;
    return j == top;
  }));
  EXPECT_EQ(calls, 6);  // +z is the last one tried
  EXPECT_FALSE(g.anyFaceNeighbour(0, Key(0, 0, 0), [&](std::size_t j) { return j == top; }));
}

TEST(BoxGrid, FaceNeighbourStepsSayAxisAndSign) {
  const BoxGrid g(Key(0, 0, 0), Key(3, 2, 2));
  // Every cell: each neighbour j comes with the step that leads there, in the order -x, +x,
  // -y, +y, -z, +z, and the same cells as forEachFaceNeighbour.
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Key k = g.key(i);
    std::vector<std::size_t> cells, plain;
    std::vector<int> order;
    g.forEachFaceNeighbourStep(i, k, [&](std::size_t j, int axis, int sign) {
      ASSERT_TRUE(axis >= 0 && axis < 3 && (sign == -1 || sign == 1));
      Key n = k;
      n[axis] += sign;
      ASSERT_TRUE(g.contains(n)) << "cell " << k.transpose();
      EXPECT_EQ(j, g.index(n));
      cells.push_back(j);
      order.push_back(2 * axis + (sign > 0 ? 1 : 0));
    });
    g.forEachFaceNeighbour(i, k, [&](std::size_t j) { plain.push_back(j); });
    EXPECT_EQ(cells, plain) << "cell " << k.transpose();
    EXPECT_TRUE(std::is_sorted(order.begin(), order.end())) << "cell " << k.transpose();
  }
  int centre = 0;
  g.forEachFaceNeighbourStep(g.index(Key(1, 1, 1)), Key(1, 1, 1),
                             [&](std::size_t, int, int) { ++centre; });
  EXPECT_EQ(centre, 6);
}

TEST(BoxGrid, AnInvertedBoxHasOneCell) {
  const BoxGrid g(Key(5, 5, 5), Key(4, 6, 0));
  EXPECT_EQ(g.max(), Key(5, 6, 5));
  EXPECT_EQ(g.size(), 2u);
  EXPECT_EQ(BoxGrid().size(), 1u);
}

}  // namespace
}  // namespace volumetric
}  // namespace active_mvs
