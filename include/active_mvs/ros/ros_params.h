/// \file
/// Reading ROS parameters into Config structs (STYLE habit 3): a parameter that is absent
/// keeps the Config's default; a parameter that is present with the wrong type or an
/// impossible value throws std::invalid_argument naming it, so the node exits non-zero at
/// start-up instead of falling back silently. Header-only; for the ROS layer only.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <ros/node_handle.h>
#include <ros/param.h>
#include <Eigen/Core>

namespace active_mvs {
namespace ros_params {

namespace detail {

/// The full names of the parameters the node asked for, read or not (its known parameters).
struct KnownParameters {
  std::mutex mutex;
  std::set<std::string> names;
};
inline KnownParameters& knownParameters() {
  static KnownParameters known;
  return known;
}
inline void noteKnown(const ros::NodeHandle& nh, const std::string& name) {
  KnownParameters& known = knownParameters();
  const std::string full = nh.resolveName(name, /*remap=*/false);
  std::lock_guard<std::mutex> lock(known.mutex);
  known.names.insert(full);
}

}  // namespace detail

/// Reads ~name into *value if it is set; throws if it has the wrong type. Every name asked
/// for becomes a known parameter of the node (rejectUnknown).
template <typename T>
void read(const ros::NodeHandle& nh, const std::string& name, T* value) {
  detail::noteKnown(nh, name);
  if (!nh.hasParam(name)) return;
  if (!nh.getParam(name, *value)) {
    throw std::invalid_argument("parameter ~" + name + " has the wrong type");
  }
}

/// Reads a non-negative integer parameter.
inline void readUnsigned(const ros::NodeHandle& nh, const std::string& name, uint32_t* value) {
  int v = static_cast<int>(*value);
  read(nh, name, &v);
  if (v < 0) throw std::invalid_argument("parameter ~" + name + " must be >= 0");
  *value = static_cast<uint32_t>(v);
}

/// Reads an integer count that must be at least min_value (a size).
inline void readCount(const ros::NodeHandle& nh, const std::string& name, std::size_t* value,
                      int min_value) {
  int v = static_cast<int>(*value);
  read(nh, name, &v);
  if (v < min_value) {
    throw std::invalid_argument("parameter ~" + name + " must be >= " +
                                std::to_string(min_value));
  }
  *value = static_cast<std::size_t>(v);
}

/// Reads an angle given in degrees into radians.
inline void readAngleDeg(const ros::NodeHandle& nh, const std::string& name, double* value_rad) {
  double deg = *value_rad * 180.0 / M_PI;
  read(nh, name, &deg);
  *value_rad = deg * M_PI / 180.0;
}

/// Reads a list of three numbers.
inline void readVector3(const ros::NodeHandle& nh, const std::string& name,
                        Eigen::Vector3d* value) {
  detail::noteKnown(nh, name);
  if (!nh.hasParam(name)) return;
  std::vector<double> v;
  if (!nh.getParam(name, v) || v.size() != 3) {
    throw std::invalid_argument("parameter ~" + name + " must be a list of 3 numbers");
  }
  *value = Eigen::Vector3d(v[0], v[1], v[2]);
}

/// What to say when a node was given no exploration box (readExplorationBox returned
/// "default"): there is no default box, the space to explore is the scene's.
inline std::string noExplorationBox(const std::string& override_ns) {
  return "no exploration box: load the scene YAML under ~scene (its bounding_box) or give ~" +
         override_ns + "/min and ~" + override_ns + "/max";
}

/// The exploration box of a node: the scene file's bounding_box (launch files load the
/// scene YAML into the node's ~scene), overridden by ~override_ns/min and ~override_ns/max.
/// Keeps *min / *max where neither is given. Returns where the box came from: "~scene/
/// bounding_box", "~<override_ns>" or "default".
inline std::string readExplorationBox(const ros::NodeHandle& nh, const std::string& override_ns,
                                      Eigen::Vector3d* min, Eigen::Vector3d* max) {
  std::string source = "default";
  for (const std::string& ns : {std::string("scene/bounding_box"), override_ns}) {
    readVector3(nh, ns + "/min", min);
    readVector3(nh, ns + "/max", max);
    if (nh.hasParam(ns + "/min") || nh.hasParam(ns + "/max")) source = "~" + ns;
  }
  return source;
}

/// Throws std::invalid_argument when a parameter under nh's namespace (a private handle:
/// ~...) is not one the node asked for through the readers above: a misspelt name
/// (`_num_sorces:=3`) would otherwise start the node with the default. The message names the
/// unknown ones and lists the known ones. Subtrees in `foreign` (relative names, e.g.
/// "scene": the scene file, of which a node reads only the box) are not checked. Call it after
/// every parameter was read. Without a master (no parameter names to list) it checks nothing.
inline void rejectUnknown(const ros::NodeHandle& nh, const std::vector<std::string>& foreign = {}) {
  std::vector<std::string> all;
  if (!ros::param::getParamNames(all)) return;
  std::string prefix = nh.getNamespace();
  if (prefix.empty() || prefix.back() != '/') prefix += '/';
  detail::KnownParameters& known = detail::knownParameters();
  std::lock_guard<std::mutex> lock(known.mutex);
  std::vector<std::string> unknown;
  for (const std::string& name : all) {
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string relative = name.substr(prefix.size());
    bool skip = known.names.count(name) > 0;
    for (const std::string& f : foreign)
      skip = skip || relative == f || relative.compare(0, f.size() + 1, f + "/") == 0;
    if (!skip) unknown.push_back("~" + relative);
  }
  if (unknown.empty()) return;
  std::sort(unknown.begin(), unknown.end());
  std::string msg = "unknown parameter" + std::string(unknown.size() > 1 ? "s" : "") + " ";
  for (std::size_t i = 0; i < unknown.size(); ++i) msg += (i ? ", " : "") + unknown[i];
  msg += " (known:";
  for (const std::string& name : known.names) {
    if (name.compare(0, prefix.size(), prefix) == 0) msg += " " + name.substr(prefix.size());
  }
  for (const std::string& f : foreign) msg += " " + f + "/...";
  throw std::invalid_argument(msg + ")");
}

}  // namespace ros_params
}  // namespace active_mvs
