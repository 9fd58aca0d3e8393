// The PointCloud2 formats of ros/cloud_conversions.h: each writer read back by its reader.
#include <cmath>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>
#include <sensor_msgs/point_cloud2_iterator.h>

#include "active_mvs/ros/cloud_conversions.h"

namespace rc = active_mvs::ros_conv;
using active_mvs::surfel::Surfel;

namespace {

std_msgs::Header worldHeader() {
  std_msgs::Header h;
  h.frame_id = "world";
  h.stamp = ros::Time(3.25);
  return h;
}

std::vector<Eigen::Vector3d> somePoints() {
  // Float-representable values, so that the round trip is exact.
  return {{0.5, -1.25, 3.0}, {100.0, 0.0, -0.125}, {-7.75, 2.5, 1e3}};
}

TEST(CloudConversions, PointsRoundTrip) {
  const auto points = somePoints();
  const sensor_msgs::PointCloud2 cloud = rc::cloudFromPoints(points, worldHeader());
  EXPECT_EQ(cloud.header.frame_id, "world");
  EXPECT_EQ(cloud.height, 1u);
  EXPECT_EQ(cloud.width, points.size());
  EXPECT_EQ(cloud.point_step, 12u);
  std::vector<Eigen::Vector3d> back;
  std::string why;
  ASSERT_TRUE(rc::pointsFromCloud(cloud, &back, &why)) << why;
  EXPECT_EQ(back, points);
  // An empty cloud is a valid one.
  ASSERT_TRUE(rc::pointsFromCloud(rc::cloudFromPoints({}, worldHeader()), &back, &why)) << why;
  EXPECT_TRUE(back.empty());
}

TEST(CloudConversions, PointsWithIntensityRoundTrip) {
  const auto points = somePoints();
  const std::vector<float> intensity = {0.f, 128.f, 255.f};
  const auto cloud = rc::cloudFromPoints(points, intensity, worldHeader());
  // Standard tools see the fields.
  sensor_msgs::PointCloud2ConstIterator<float> ii(cloud, "intensity");
  EXPECT_EQ(ii[0], 0.f);
  std::vector<Eigen::Vector3d> back;
  std::vector<float> back_i;
  std::string why;
  ASSERT_TRUE(rc::pointsFromCloud(cloud, &back, &back_i, &why)) << why;
  EXPECT_EQ(back, points);
  EXPECT_EQ(back_i, intensity);
  // The positions of any cloud with x y z.
  ASSERT_TRUE(rc::pointsFromCloud(cloud, &back, &why)) << why;
  EXPECT_EQ(back, points);
  // No intensity in a points cloud.
  EXPECT_FALSE(
      rc::pointsFromCloud(rc::cloudFromPoints(points, worldHeader()), &back, &back_i, &why));
  EXPECT_NE(why.find("no field intensity"), std::string::npos) << why;
}

TEST(CloudConversions, SurfelsRoundTrip) {
  std::vector<Surfel> surfels(3);
  surfels[0].p_W = {1.f, 2.f, 3.f};
  surfels[0].n_W = {0.f, -1.f, 0.f};
  surfels[0].rgb = {{255, 0, 17}};
  surfels[0].radius_m = 0.03f;
  surfels[0].weight = 4.5f;
  surfels[1].p_W = {-0.5f, 0.25f, 10.f};
  surfels[1].n_W = Eigen::Vector3f(1.f, 1.f, 0.f).normalized();
  surfels[1].rgb = {{0, 0, 0}};
  surfels[1].radius_m = 0.1f;
  surfels[1].weight = 0.f;
  surfels[2].p_W = {0.f, 0.f, std::numeric_limits<float>::quiet_NaN()};  // kept as written
  surfels[2].rgb = {{1, 2, 3}};
  const sensor_msgs::PointCloud2 cloud = rc::cloudFromSurfels(surfels, worldHeader());
  ASSERT_EQ(cloud.fields.size(), rc::kSurfelCloudFields.size());
  for (std::size_t i = 0; i < cloud.fields.size(); ++i)
    EXPECT_EQ(cloud.fields[i].name, rc::kSurfelCloudFields[i]);
  EXPECT_EQ(cloud.point_step, 36u);
  // rgb packed as PCL does (0x00RRGGBB in the float's bits).
  sensor_msgs::PointCloud2ConstIterator<float> rgb(cloud, "rgb");
  std::uint32_t bits;
  std::memcpy(&bits, &rgb[0], sizeof(bits));
  EXPECT_EQ(bits, 0x00ff0011u);

  std::vector<Surfel> back;
  std::string why;
  ASSERT_TRUE(rc::surfelsFromCloud(cloud, &back, &why)) << why;
  ASSERT_EQ(back.size(), surfels.size());
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back[i].p_W, surfels[i].p_W) << i;
    EXPECT_EQ(back[i].n_W, surfels[i].n_W) << i;
    EXPECT_EQ(back[i].rgb, surfels[i].rgb) << i;
    EXPECT_EQ(back[i].radius_m, surfels[i].radius_m) << i;
    EXPECT_EQ(back[i].weight, surfels[i].weight) << i;
  }
  EXPECT_TRUE(std::isnan(back[2].p_W.z()));
  EXPECT_EQ(back[2].rgb, surfels[2].rgb);

  // The visiting writer makes the same bytes.
  sensor_msgs::PointCloud2 visited = rc::surfelCloud(surfels.size(), worldHeader());
  for (std::size_t i = 0; i < surfels.size(); ++i) rc::setSurfel(i, surfels[i], &visited);
  EXPECT_EQ(visited.data, cloud.data);
}

TEST(CloudConversions, ReadersRejectMalformedClouds) {
  const std::vector<Surfel> surfels(4);
  const sensor_msgs::PointCloud2 good = rc::cloudFromSurfels(surfels, worldHeader());
  std::vector<Surfel> out;
  std::vector<Eigen::Vector3d> points;
  std::string why;

  sensor_msgs::PointCloud2 bad = good;
  bad.data.resize(7);
  EXPECT_FALSE(rc::surfelsFromCloud(bad, &out, &why));
  EXPECT_NE(why.find("data shorter"), std::string::npos) << why;
  EXPECT_FALSE(rc::surfelsFromCloud(bad, &out, nullptr));  // null why tolerated

  bad = good;
  bad.fields[7].name = "size";
  EXPECT_FALSE(rc::surfelsFromCloud(bad, &out, &why));
  EXPECT_NE(why.find("no field radius"), std::string::npos) << why;
  EXPECT_TRUE(rc::pointsFromCloud(bad, &points, &why)) << why;  // positions still readable

  bad = good;
  bad.fields[1].datatype = sensor_msgs::PointField::FLOAT64;
  EXPECT_FALSE(rc::pointsFromCloud(bad, &points, &why));
  EXPECT_NE(why.find("field y is not one float32"), std::string::npos) << why;

  bad = good;
  bad.fields[2].offset = bad.point_step - 2;
  EXPECT_FALSE(rc::pointsFromCloud(bad, &points, &why));
  EXPECT_NE(why.find("beyond point_step"), std::string::npos) << why;

  bad = good;
  bad.is_bigendian = true;
  EXPECT_FALSE(rc::pointsFromCloud(bad, &points, &why));
  EXPECT_NE(why.find("big-endian"), std::string::npos) << why;
}

TEST(CloudConversions, ReadersAcceptOtherLayouts) {
  // An organised 2 x 2 cloud with padding and an extra field, as other tools write them.
  sensor_msgs::PointCloud2 cloud;
  cloud.height = 2;
  cloud.width = 2;
  sensor_msgs::PointCloud2Modifier mod(cloud);
  mod.setPointCloud2FieldsByString(2, "xyz", "rgb");
  sensor_msgs::PointCloud2Iterator<float> x(cloud, "x");
  for (int i = 0; i < 4; ++i, ++x) {
    x[0] = static_cast<float>(i);
    x[1] = 2.f * i;
    x[2] = -1.f * i;
  }
  std::vector<Eigen::Vector3d> points;
  std::string why;
  ASSERT_TRUE(rc::pointsFromCloud(cloud, &points, &why)) << why;
  ASSERT_EQ(points.size(), 4u);
  EXPECT_EQ(points[3], Eigen::Vector3d(3, 6, -3));
}

}  // namespace
