#include "active_mvs/ros/cloud_conversions.h"

#include <cassert>
#include <cstdint>
#include <cstring>

namespace active_mvs {
namespace ros_conv {

namespace {

constexpr std::uint32_t kFloatBytes = sizeof(float);

const std::vector<std::string> kPointFields = {"x", "y", "z"};
const std::vector<std::string> kIntensityFields = {"x", "y", "z", "intensity"};

void setWhy(std::string* why, const std::string& reason) {
  if (why != nullptr) *why = reason;
}

float packRgb(const std::array<std::uint8_t, 3>& rgb) {
  const std::uint32_t v = (static_cast<std::uint32_t>(rgb[0]) << 16) |
                          (static_cast<std::uint32_t>(rgb[1]) << 8) | rgb[2];
  float f;
  std::memcpy(&f, &v, sizeof(f));
  return f;
}

std::array<std::uint8_t, 3> unpackRgb(float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, sizeof(v));
  return {{static_cast<std::uint8_t>((v >> 16) & 0xff), static_cast<std::uint8_t>((v >> 8) & 0xff),
           static_cast<std::uint8_t>(v & 0xff)}};
}

// Writes v to out[0..2].
void put3(const Eigen::Vector3f& v, float* out) {
  out[0] = v.x();
  out[1] = v.y();
  out[2] = v.z();
}

// The first point's first float of a cloud made by float32Cloud.
float* floats(sensor_msgs::PointCloud2* cloud) {
  return reinterpret_cast<float*>(cloud->data.data());
}

}  // namespace

const std::vector<std::string> kSurfelCloudFields = {
    "x", "y", "z", "normal_x", "normal_y", "normal_z", "rgb", "radius", "weight"};

sensor_msgs::PointCloud2 float32Cloud(const std::vector<std::string>& fields, std::size_t n,
                                      const std_msgs::Header& header) {
  sensor_msgs::PointCloud2 cloud;
  cloud.header = header;
  cloud.fields.reserve(fields.size());
  for (std::size_t i = 0; i < fields.size(); ++i) {
    sensor_msgs::PointField f;
    f.name = fields[i];
    f.offset = static_cast<std::uint32_t>(i) * kFloatBytes;
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    cloud.fields.push_back(f);
  }
  cloud.is_bigendian = false;
  cloud.point_step = static_cast<std::uint32_t>(fields.size()) * kFloatBytes;
  cloud.height = 1;
  cloud.width = static_cast<std::uint32_t>(n);
  cloud.row_step = cloud.width * cloud.point_step;
  cloud.data.assign(static_cast<std::size_t>(cloud.row_step), 0);
  return cloud;
}

bool float32Fields(const sensor_msgs::PointCloud2& cloud, const std::vector<std::string>& fields,
                   std::vector<float>* values, std::string* why) {
  std::vector<std::int64_t> offset(fields.size(), -1);
  for (const sensor_msgs::PointField& f : cloud.fields) {
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (f.name != fields[i]) continue;
      if (f.datatype != sensor_msgs::PointField::FLOAT32 || f.count != 1) {
        setWhy(why, "field " + fields[i] + " is not one float32");
        return false;
      }
      offset[i] = f.offset;
    }
  }
  for (std::size_t i = 0; i < fields.size(); ++i) {
    if (offset[i] < 0) {
      setWhy(why, "no field " + fields[i]);
      return false;
    }
    if (static_cast<std::uint64_t>(offset[i]) + kFloatBytes > cloud.point_step) {
      setWhy(why, "field offset beyond point_step");
      return false;
    }
  }
  const std::uint64_t w = cloud.width, h = cloud.height;
  if (static_cast<std::uint64_t>(cloud.row_step) < w * cloud.point_step ||
      cloud.data.size() < static_cast<std::uint64_t>(cloud.row_step) * h) {
    setWhy(why, "data shorter than width x height x point_step");
    return false;
  }
  if (cloud.is_bigendian) {
    setWhy(why, "big-endian clouds are not supported");
    return false;
  }
  values->clear();
  values->reserve(w * h * fields.size());
  for (std::uint64_t r = 0; r < h; ++r) {
    for (std::uint64_t c = 0; c < w; ++c) {
      const std::uint8_t* p = cloud.data.data() + r * cloud.row_step + c * cloud.point_step;
      for (const std::int64_t o : offset) {
        float v;
        std::memcpy(&v, p + o, sizeof(float));
        values->push_back(v);
      }
    }
  }
  return true;
}

sensor_msgs::PointCloud2 cloudFromPoints(const std::vector<Eigen::Vector3d>& points,
                                         const std_msgs::Header& header) {
  sensor_msgs::PointCloud2 cloud = float32Cloud(kPointFields, points.size(), header);
  float* out = floats(&cloud);
  for (const Eigen::Vector3d& p : points) {
    put3(p.cast<float>(), out);
    out += kPointFields.size();
  }
  return cloud;
}

bool pointsFromCloud(const sensor_msgs::PointCloud2& cloud, std::vector<Eigen::Vector3d>* points,
                     std::string* why) {
  std::vector<float> v;
  if (!float32Fields(cloud, kPointFields, &v, why)) return false;
  points->clear();
  points->reserve(v.size() / 3);
  for (std::size_t i = 0; i + 2 < v.size(); i += 3) points->emplace_back(v[i], v[i + 1], v[i + 2]);
  return true;
}

sensor_msgs::PointCloud2 cloudFromPoints(const std::vector<Eigen::Vector3d>& points,
                                         const std::vector<float>& intensities,
                                         const std_msgs::Header& header) {
  assert(points.size() == intensities.size());
  sensor_msgs::PointCloud2 cloud = float32Cloud(kIntensityFields, points.size(), header);
  float* out = floats(&cloud);
  for (std::size_t i = 0; i < points.size(); ++i) {
    put3(points[i].cast<float>(), out);
    out[3] = intensities[i];
    out += kIntensityFields.size();
  }
  return cloud;
}

bool pointsFromCloud(const sensor_msgs::PointCloud2& cloud, std::vector<Eigen::Vector3d>* points,
                     std::vector<float>* intensities, std::string* why) {
  std::vector<float> v;
  if (!float32Fields(cloud, kIntensityFields, &v, why)) return false;
  points->clear();
  intensities->clear();
  for (std::size_t i = 0; i + 3 < v.size(); i += 4) {
    points->emplace_back(v[i], v[i + 1], v[i + 2]);
    intensities->push_back(v[i + 3]);
  }
  return true;
}

sensor_msgs::PointCloud2 surfelCloud(std::size_t n, const std_msgs::Header& header) {
  return float32Cloud(kSurfelCloudFields, n, header);
}

void setSurfel(std::size_t i, const surfel::Surfel& s, sensor_msgs::PointCloud2* cloud) {
  assert(cloud->point_step == kSurfelCloudFields.size() * kFloatBytes);
  assert(i < cloud->width);
  float* out = floats(cloud) + i * kSurfelCloudFields.size();
  put3(s.p_W, out);
  put3(s.n_W, out + 3);
  out[6] = packRgb(s.rgb);
  out[7] = s.radius_m;
  out[8] = s.weight;
}

sensor_msgs::PointCloud2 cloudFromSurfels(const std::vector<surfel::Surfel>& surfels,
                                          const std_msgs::Header& header) {
  sensor_msgs::PointCloud2 cloud = surfelCloud(surfels.size(), header);
  for (std::size_t i = 0; i < surfels.size(); ++i) setSurfel(i, surfels[i], &cloud);
  return cloud;
}

bool surfelsFromCloud(const sensor_msgs::PointCloud2& cloud, std::vector<surfel::Surfel>* surfels,
                      std::string* why) {
  std::vector<float> v;
  if (!float32Fields(cloud, kSurfelCloudFields, &v, why)) return false;
  const std::size_t k = kSurfelCloudFields.size();
  surfels->assign(v.size() / k, surfel::Surfel());
  for (std::size_t i = 0; i < surfels->size(); ++i) {
    const float* in = v.data() + i * k;
    surfel::Surfel& s = (*surfels)[i];
    s.p_W = Eigen::Vector3f(in[0], in[1], in[2]);
    s.n_W = Eigen::Vector3f(in[3], in[4], in[5]);
    s.rgb = unpackRgb(in[6]);
    s.radius_m = in[7];
    s.weight = in[8];
  }
  return true;
}

}  // namespace ros_conv
}  // namespace active_mvs
