#include "active_mvs/sim/vehicle_model.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include <tinyxml2.h>
#include <urdf_model/model.h>
#include <urdf_parser/urdf_parser.h>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace sim {

namespace {

bool finitePositive(double v) { return std::isfinite(v) && v > 0.0; }

common::Transform transformFromUrdf(const urdf::Pose& pose) {
  double qx, qy, qz, qw;
  pose.rotation.getQuaternion(qx, qy, qz, qw);
  common::Transform T = common::Transform::Identity();
  T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return T;
}

// T_B_L of a link by chaining the joints from the root; false if the link is not below base.
bool linkInBase(const urdf::ModelInterface& urdf_model, const std::string& base,
                const std::string& link_name, common::Transform* T_B_L) {
  common::Transform T = common::Transform::Identity();
  urdf::LinkConstSharedPtr link = urdf_model.getLink(link_name);
  int guard = 0;
  while (link && link->name != base) {
    if (!link->parent_joint || ++guard > 1000) return false;
    T = transformFromUrdf(link->parent_joint->parent_to_joint_origin_transform) * T;
    link = urdf_model.getLink(link->parent_joint->parent_link_name);
  }
  if (!link) return false;
  *T_B_L = T;
  return true;
}

bool readAttribute(const tinyxml2::XMLElement* element, const char* attribute,
                   const std::string& where, double* value, std::string* why) {
  const char* text = element->Attribute(attribute);
  if (text == nullptr) {
    return common::invalid(why, where + ": <active_mvs_multirotor> lacks attribute '" + attribute + "'");
  }
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v)) {
    return common::invalid(why, where + ": <active_mvs_multirotor> attribute '" + attribute + "' is not a number: '" +
           text + "'");
  }
  *value = v;
  return true;
}

}  // namespace

bool VehicleModel::isValid(std::string* why) const {
  std::ostringstream err;
  if (!finitePositive(mass_kg))
    err << "mass_kg must be > 0, got " << mass_kg;
  else if (!inertia_kgm2.allFinite() || (inertia_kgm2 - inertia_kgm2.transpose()).norm() > 1e-9 ||
           Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(inertia_kgm2).eigenvalues().minCoeff() <=
               0.0)
    err << "inertia_kgm2 must be symmetric positive definite";
  else if (rotors.size() < 4)
    err << "at least 4 rotors are needed, got " << rotors.size();
  else if (!finitePositive(thrust_coefficient_Ns2))
    err << "thrust_coefficient must be > 0";
  else if (!(std::isfinite(moment_coefficient_m) && moment_coefficient_m > 0.0))
    err << "moment_coefficient must be > 0";
  else if (!finitePositive(motor_time_constant_s))
    err << "motor_time_constant must be > 0";
  else if (!finitePositive(max_rotor_speed_rad_s))
    err << "max rotor speed (joint limit velocity) must be > 0";
  else if (!(std::isfinite(linear_drag_coefficient_Ns_m) && linear_drag_coefficient_Ns_m >= 0.0))
    err << "linear_drag_coefficient must be >= 0";
  else if (!(std::isfinite(angular_drag_coefficient_Nms) && angular_drag_coefficient_Nms >= 0.0))
    err << "angular_drag_coefficient must be >= 0";
  else if (!(collision.half_extents_m.allFinite() && collision.half_extents_m.x() > 0.0))
    err << "collision shape must have positive size";
  else if (!common::isValidTransform(T_B_Cl) || !common::isValidTransform(T_B_Cr))
    err << "camera transforms must be proper rigid transforms";
  else if (hoverRotorSpeed() >= 0.9 * max_rotor_speed_rad_s)
    err << "hover rotor speed " << hoverRotorSpeed() << " rad/s leaves no margin below the maximum "
        << max_rotor_speed_rad_s;
  else {
    for (const Rotor& rotor : rotors) {
      if (!rotor.p_B.allFinite() || (rotor.spin_direction != 1 && rotor.spin_direction != -1)) {
        err << "rotor " << rotor.name << ": position must be finite and spin direction +-1";
        break;
      }
    }
    if (err.str().empty()) {
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(allocationMatrix());
      if (svd.rank() < 4) err << "the rotor layout cannot produce thrust and all three torques";
    }
  }
  if (err.str().empty()) return true;
  return common::invalid(why, err.str());
}

double VehicleModel::hoverRotorSpeed(double gravity_m_s2) const {
  return std::sqrt(
      mass_kg * gravity_m_s2 /
      (static_cast<double>(std::max<size_t>(rotors.size(), 1)) * thrust_coefficient_Ns2));
}

double VehicleModel::baselineM() const {
  return (T_B_Cl.translation() - T_B_Cr.translation()).norm();
}

double VehicleModel::cameraPitchDownRad() const {
  const Eigen::Vector3d z = T_B_Cl.linear().col(2);  // the optical axis in base_link
  return std::atan2(-z.z(), z.head<2>().norm());
}

bool VehicleModel::setCameraPitchDown(double pitch_down_rad) {
  if (!(std::abs(pitch_down_rad) < M_PI / 2)) return false;
  // A rotation about body y by +a turns x toward -z: it pitches the cameras down by a.
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(pitch_down_rad - cameraPitchDownRad(), Eigen::Vector3d::UnitY())
          .toRotationMatrix();
  const Eigen::Vector3d c = 0.5 * (T_B_Cl.translation() + T_B_Cr.translation());
  for (common::Transform* T : {&T_B_Cl, &T_B_Cr}) {
    T->linear() = R * T->linear();
    T->translation() = c + R * (T->translation() - c);
  }
  return true;
}

Eigen::Matrix<double, 4, Eigen::Dynamic> VehicleModel::allocationMatrix() const {
  Eigen::Matrix<double, 4, Eigen::Dynamic> A(4, rotors.size());
  for (size_t i = 0; i < rotors.size(); ++i) {
    const double kf = thrust_coefficient_Ns2;
    // torque of F e_z applied at p: p x F e_z = (y F, -x F, 0); reaction torque against spin.
    A(0, i) = kf;
    A(1, i) = kf * rotors[i].p_B.y();
    A(2, i) = -kf * rotors[i].p_B.x();
    A(3, i) = -rotors[i].spin_direction * moment_coefficient_m * kf;
  }
  return A;
}

bool loadVehicleModelFromUrdfFile(const std::string& path, VehicleModel* model, std::string* why) {
  tinyxml2::XMLDocument doc;
  if (doc.LoadFile(path.c_str()) != tinyxml2::XML_SUCCESS) {
    return common::invalid(why, path + ": cannot read or parse the URDF file (" +
           std::string(doc.ErrorStr() ? doc.ErrorStr() : "unknown error") + ")");
  }
  tinyxml2::XMLPrinter printer;
  doc.Print(&printer);
  return loadVehicleModelFromUrdfString(printer.CStr(), path, model, why);
}

bool loadVehicleModelFromUrdfString(const std::string& xml, const std::string& source,
                                    VehicleModel* model, std::string* why) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str()) != tinyxml2::XML_SUCCESS) {
    return common::invalid(why, source + ": malformed XML (" + std::string(doc.ErrorStr() ? doc.ErrorStr() : "") + ")");
  }
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) {
    return common::invalid(why, source + ": no <robot> element");
  }
  urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDF(xml);
  if (!urdf_model) {
    return common::invalid(why, source + ": urdfdom rejected the URDF (see the console_bridge messages above)");
  }
  VehicleModel m;
  m.name = urdf_model->getName();
  const std::string base = "base_link";
  urdf::LinkConstSharedPtr base_link = urdf_model->getLink(base);
  if (!base_link) {
    return common::invalid(why, source + ": no link named 'base_link'");
  }

  // Rotor aerodynamics from the custom element.
  const tinyxml2::XMLElement* params = robot->FirstChildElement("active_mvs_multirotor");
  if (params == nullptr) {
    return common::invalid(why, source + ": no <active_mvs_multirotor> element (rotor coefficients)");
  }
  if (!readAttribute(params, "thrust_coefficient", source, &m.thrust_coefficient_Ns2, why) ||
      !readAttribute(params, "moment_coefficient", source, &m.moment_coefficient_m, why) ||
      !readAttribute(params, "motor_time_constant", source, &m.motor_time_constant_s, why) ||
      !readAttribute(params, "linear_drag_coefficient", source, &m.linear_drag_coefficient_Ns_m,
                     why) ||
      !readAttribute(params, "angular_drag_coefficient", source, &m.angular_drag_coefficient_Nms,
                     why))
    return false;

  // Mass and inertia: the sum over all links, about base_link.
  std::vector<urdf::LinkSharedPtr> links;
  urdf_model->getLinks(links);
  double mass = 0.0;
  Eigen::Vector3d first_moment = Eigen::Vector3d::Zero();
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
  for (const urdf::LinkSharedPtr& link : links) {
    if (!link->inertial) continue;
    const urdf::Inertial& in = *link->inertial;
    common::Transform T_B_L;
    if (!linkInBase(*urdf_model, base, link->name, &T_B_L)) {
      return common::invalid(why, source + ": link '" + link->name + "' is not attached below base_link");
    }
    if (!(std::isfinite(in.mass) && in.mass >= 0.0)) {
      return common::invalid(why, source + ": link '" + link->name + "' <inertial><mass> must be >= 0");
    }
    const common::Transform T_B_I = T_B_L * transformFromUrdf(in.origin);
    Eigen::Matrix3d I_local;
    I_local << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Eigen::Matrix3d R = T_B_I.linear();
    const Eigen::Vector3d c = T_B_I.translation();
    // Parallel-axis theorem about the base_link origin.
    inertia += R * I_local * R.transpose() +
               in.mass * (c.squaredNorm() * Eigen::Matrix3d::Identity() - c * c.transpose());
    mass += in.mass;
    first_moment += in.mass * c;
  }
  if (!(mass > 0.0)) {
    return common::invalid(why, source + ": the links have no mass (<inertial><mass>)");
  }
  const Eigen::Vector3d com = first_moment / mass;
  if (com.norm() > 0.01) {
    std::ostringstream err;
    err << source << ": the mass centre (" << com.transpose()
        << ") must lie within 0.01 m of the base_link origin";
    return common::invalid(why, err.str());
  }
  // Inertia about the mass centre.
  m.mass_kg = mass;
  m.inertia_kgm2 =
      inertia - mass * (com.squaredNorm() * Eigen::Matrix3d::Identity() - com * com.transpose());

  // Rotors: continuous joints from base_link, in name order (base_link->child_joints).
  std::map<std::string, urdf::JointSharedPtr> rotor_joints;
  for (const urdf::JointSharedPtr& joint : base_link->child_joints) {
    if (joint->type == urdf::Joint::CONTINUOUS) rotor_joints[joint->name] = joint;
  }
  double max_speed = -1.0;
  for (const auto& entry : rotor_joints) {
    const urdf::Joint& joint = *entry.second;
    Rotor rotor;
    rotor.name = joint.name;
    rotor.p_B = transformFromUrdf(joint.parent_to_joint_origin_transform).translation();
    const Eigen::Vector3d axis =
        transformFromUrdf(joint.parent_to_joint_origin_transform).linear() *
        Eigen::Vector3d(joint.axis.x, joint.axis.y, joint.axis.z);
    if (std::abs(std::abs(axis.z()) - 1.0) > 1e-3) {
      *why =
          source + ": rotor joint '" + joint.name + "' <axis> must be 0 0 1 or 0 0 -1 in base_link";
      return false;
    }
    rotor.spin_direction = axis.z() > 0.0 ? 1 : -1;
    if (!joint.limits || !finitePositive(joint.limits->velocity)) {
      return common::invalid(why, source + ": rotor joint '" + joint.name + "' needs <limit velocity> > 0 (rad/s)");
    }
    if (max_speed >= 0.0 && joint.limits->velocity != max_speed) {
      return common::invalid(why, source + ": rotor joint '" + joint.name +
             "' <limit velocity> differs from the other rotors'");
    }
    max_speed = joint.limits->velocity;
    m.rotors.push_back(rotor);
  }
  m.max_rotor_speed_rad_s = max_speed;

  // Cameras.
  if (!linkInBase(*urdf_model, base, "camera_left_optical", &m.T_B_Cl)) {
    return common::invalid(why, source + ": no link 'camera_left_optical' below base_link");
  }
  if (!linkInBase(*urdf_model, base, "camera_right_optical", &m.T_B_Cr)) {
    return common::invalid(why, source + ": no link 'camera_right_optical' below base_link");
  }

  // Collision shape.
  if (!base_link->collision || !base_link->collision->geometry) {
    return common::invalid(why, source + ": base_link needs a <collision><geometry>");
  }
  const urdf::Geometry& geometry = *base_link->collision->geometry;
  if (geometry.type == urdf::Geometry::CYLINDER) {
    const auto& c = static_cast<const urdf::Cylinder&>(geometry);
    m.collision.type = CollisionShape::Type::kCylinder;
    m.collision.half_extents_m = Eigen::Vector3d(c.radius, c.radius, 0.5 * c.length);
  } else if (geometry.type == urdf::Geometry::BOX) {
    const auto& b = static_cast<const urdf::Box&>(geometry);
    m.collision.type = CollisionShape::Type::kBox;
    m.collision.half_extents_m = 0.5 * Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
  } else if (geometry.type == urdf::Geometry::SPHERE) {
    const auto& s = static_cast<const urdf::Sphere&>(geometry);
    m.collision.type = CollisionShape::Type::kSphere;
    m.collision.half_extents_m = Eigen::Vector3d::Constant(s.radius);
  } else {
    return common::invalid(why, source + ": base_link <collision><geometry> must be a cylinder, box or sphere");
  }
  if (transformFromUrdf(base_link->collision->origin).translation().norm() > 1e-9) {
    return common::invalid(why, source + ": base_link <collision><origin> must be at the base_link origin");
  }

  std::string invalid;
  if (!m.isValid(&invalid)) {
    return common::invalid(why, source + ": " + invalid);
  }
  *model = m;
  return true;
}

}  // namespace sim
}  // namespace active_mvs
