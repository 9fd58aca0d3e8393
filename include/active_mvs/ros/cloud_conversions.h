/// \file
/// The PointCloud2 formats the nodes publish, each with its one writer and its one reader
/// (STYLE.md habit 12), unit-tested as round trips (test/unit/ros/test_cloud_conversions.cpp):
///
/// | format                  | fields (float32, packed, this order)                       | topic |
/// |-------------------------|------------------------------------------------------------|------------------|
/// | points                  | x y z                                                      |
/// octomap/occupied | | points with intensity   | x y z intensity | depth/cloud      | | surfels |
/// x y z normal_x normal_y normal_z rgb radius weight         | surfel/surfels   |
///
/// Writers make unorganised (height 1), little-endian clouds. Readers accept any layout
/// that carries the named float32 fields (other fields, padding and several rows are
/// ignored) and reject an inconsistent one with the reason in *why; none throws. Points
/// are returned as written, non-finite ones included: what to do with them is the caller's.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Header.h>
#include <Eigen/Core>

#include "active_mvs/surfel/surfel.h"

namespace active_mvs {
namespace ros_conv {

/// The surfel format's fields, in order (surfel/surfels, DESIGN.md).
extern const std::vector<std::string> kSurfelCloudFields;

/// An unorganised cloud of n points (data zeroed) whose fields are the named float32
/// values, packed in the given order (point_step = 4 x fields).
sensor_msgs::PointCloud2 float32Cloud(const std::vector<std::string>& fields, std::size_t n,
                                      const std_msgs::Header& header);

/// The named float32 fields of every point, point after point (fields.size() values a
/// point, in the order of `fields`). False, with the reason, for a missing field, one that is
/// not a single float32 or lies beyond point_step, data shorter than the declared size, or
/// a big-endian cloud. An empty cloud is valid (no values).
bool float32Fields(const sensor_msgs::PointCloud2& cloud, const std::vector<std::string>& fields,
                   std::vector<float>* values, std::string* why);

/// Points format (x y z), e.g. occupied voxel centres; the points are rounded to float.
sensor_msgs::PointCloud2 cloudFromPoints(const std::vector<Eigen::Vector3d>& points,
                                         const std_msgs::Header& header);
/// Reader of the points format (and of the positions of any cloud with x y z).
bool pointsFromCloud(const sensor_msgs::PointCloud2& cloud, std::vector<Eigen::Vector3d>* points,
                     std::string* why);

/// Points-with-intensity format (x y z intensity), e.g. depth/cloud. `intensities` has one
/// value a point (asserted).
sensor_msgs::PointCloud2 cloudFromPoints(const std::vector<Eigen::Vector3d>& points,
                                         const std::vector<float>& intensities,
                                         const std_msgs::Header& header);
/// Reader of the points-with-intensity format.
bool pointsFromCloud(const sensor_msgs::PointCloud2& cloud, std::vector<Eigen::Vector3d>* points,
                     std::vector<float>* intensities, std::string* why);

/// Surfel format: a cloud with room for n surfels, to be filled with setSurfel (for a
/// writer that visits the map instead of copying it).
sensor_msgs::PointCloud2 surfelCloud(std::size_t n, const std_msgs::Header& header);
/// Writes surfel s as point i (< n) of a cloud made by surfelCloud(n, ...): position, normal,
/// colour (packed as PCL does: 0x00RRGGBB in the bits of a float), radius and weight.
void setSurfel(std::size_t i, const surfel::Surfel& s, sensor_msgs::PointCloud2* cloud);
/// The surfel format of the given surfels.
sensor_msgs::PointCloud2 cloudFromSurfels(const std::vector<surfel::Surfel>& surfels,
                                          const std_msgs::Header& header);
/// Reader of the surfel format: position, normal, colour, radius and weight of each point
/// (the other Surfel members keep their defaults).
bool surfelsFromCloud(const sensor_msgs::PointCloud2& cloud, std::vector<surfel::Surfel>* surfels,
                      std::string* why);

}  // namespace ros_conv
}  // namespace active_mvs
