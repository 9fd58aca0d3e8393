#include "active_mvs/sim/vehicle_dynamics.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <random>
#include <sstream>

#include <btBulletDynamicsCommon.h>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace sim {

common::Transform VehicleState::T_W_B() const {
  common::Transform T = common::Transform::Identity();
  T.linear() = q_W_B.normalized().toRotationMatrix();
  T.translation() = p_W;
  return T;
}

bool CollisionMesh::isValid(std::string* why) const {
  for (size_t i = 0; i < vertices_W.size(); ++i) {
    if (!vertices_W[i].allFinite())
      return common::invalid(why, "collision mesh vertex " + std::to_string(i) + " is not finite");
  }
  const int n = static_cast<int>(vertices_W.size());
  for (size_t i = 0; i < triangles.size(); ++i) {
    const Eigen::Vector3i& t = triangles[i];
    if (t.minCoeff() < 0 || t.maxCoeff() >= n)
      return common::invalid(
          why, "collision mesh triangle " + std::to_string(i) + " has a vertex index out of range");
  }
  return true;
}

bool VehicleDynamics::Config::isValid(std::string* why) const {
  std::ostringstream err;
  if (!(std::isfinite(gravity_m_s2) && gravity_m_s2 >= 0.0))
    err << "gravity_m_s2 must be >= 0";
  else if (!std::isfinite(ground_height_m))
    err << "ground_height_m must be finite";
  else if (!(std::isfinite(contact_distance_m) && contact_distance_m >= 0.0))
    err << "contact_distance_m must be >= 0";
  else if (!(std::isfinite(disturbance_force_stddev_N) && disturbance_force_stddev_N >= 0.0))
    err << "disturbance_force_stddev_N must be >= 0";
  if (err.str().empty()) return true;
  return common::invalid(why, err.str());
}

/// Everything Bullet, in declaration order of construction.
struct VehicleDynamics::Bullet {
  btDefaultCollisionConfiguration collision_config;
  btCollisionDispatcher dispatcher{&collision_config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &collision_config};

  // Scene mesh (the arrays must outlive the shape).
  std::vector<btScalar> vertices;
  std::vector<int> indices;
  std::unique_ptr<btTriangleIndexVertexArray> mesh_array;
  std::unique_ptr<btBvhTriangleMeshShape> mesh_shape;
  std::unique_ptr<btRigidBody> mesh_body;

  std::unique_ptr<btStaticPlaneShape> ground_shape;
  std::unique_ptr<btRigidBody> ground_body;

  std::unique_ptr<btCollisionShape> vehicle_shape;
  std::unique_ptr<btRigidBody> vehicle;

  std::mt19937_64 rng;
  std::normal_distribution<double> normal{0.0, 1.0};

  ~Bullet() {
    if (vehicle) world.removeRigidBody(vehicle.get());
    if (ground_body) world.removeRigidBody(ground_body.get());
    if (mesh_body) world.removeRigidBody(mesh_body.get());
  }
};

namespace {
btVector3 toBt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d fromBt(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }
}  // namespace

VehicleDynamics::VehicleDynamics(const VehicleModel& model, const Config& config,
                                 const CollisionMesh& scene, const VehicleState& initial)
    : model_(model), config_(config), state_(initial), bullet_(new Bullet) {
  Bullet& b = *bullet_;
  b.rng.seed(config_.seed);
  b.world.setGravity(btVector3(0.0, 0.0, -config_.gravity_m_s2));

  if (!scene.empty()) {
    b.vertices.reserve(scene.vertices_W.size() * 3);
    for (const Eigen::Vector3f& v : scene.vertices_W) {
      b.vertices.push_back(v.x());
      b.vertices.push_back(v.y());
      b.vertices.push_back(v.z());
    }
    b.indices.reserve(scene.triangles.size() * 3);
    for (const Eigen::Vector3i& t : scene.triangles) {
      b.indices.push_back(t.x());
      b.indices.push_back(t.y());
      b.indices.push_back(t.z());
    }
    b.mesh_array.reset(new btTriangleIndexVertexArray(
        static_cast<int>(scene.triangles.size()), b.indices.data(), 3 * sizeof(int),
        static_cast<int>(scene.vertices_W.size()), b.vertices.data(), 3 * sizeof(btScalar)));
    b.mesh_shape.reset(new btBvhTriangleMeshShape(b.mesh_array.get(), true));
    b.mesh_body.reset(new btRigidBody(0.0, nullptr, b.mesh_shape.get()));
    b.mesh_body->setFriction(0.5);
    b.world.addRigidBody(b.mesh_body.get());
  }
  if (config_.ground_plane) {
    b.ground_shape.reset(new btStaticPlaneShape(btVector3(0, 0, 1), config_.ground_height_m));
    b.ground_body.reset(new btRigidBody(0.0, nullptr, b.ground_shape.get()));
    b.ground_body->setFriction(0.5);
    b.world.addRigidBody(b.ground_body.get());
  }

  const Eigen::Vector3d& h = model_.collision.half_extents_m;
  switch (model_.collision.type) {
    case CollisionShape::Type::kCylinder:
      b.vehicle_shape.reset(new btCylinderShapeZ(toBt(h)));
      break;
    case CollisionShape::Type::kBox:
      b.vehicle_shape.reset(new btBoxShape(toBt(h)));
      break;
    case CollisionShape::Type::kSphere:
      b.vehicle_shape.reset(new btSphereShape(h.x()));
      break;
  }
  // Bullet takes the inertia in principal axes; the model's is diagonal (URDF convention
  // of this package; off-diagonal terms are ignored).
  const btVector3 inertia(model_.inertia_kgm2(0, 0), model_.inertia_kgm2(1, 1),
                          model_.inertia_kgm2(2, 2));
  btRigidBody::btRigidBodyConstructionInfo info(model_.mass_kg, nullptr, b.vehicle_shape.get(),
                                                inertia);
  info.m_linearDamping = 0.0;
  info.m_angularDamping = 0.0;
  info.m_friction = 0.5;
  info.m_restitution = 0.1;
  const Eigen::Quaterniond q = initial.q_W_B.normalized();
  info.m_startWorldTransform =
      btTransform(btQuaternion(q.x(), q.y(), q.z(), q.w()), toBt(initial.p_W));
  b.vehicle.reset(new btRigidBody(info));
  b.vehicle->setActivationState(DISABLE_DEACTIVATION);
  b.vehicle->setSleepingThresholds(0.0, 0.0);
  b.vehicle->setLinearVelocity(toBt(initial.v_W));
  b.vehicle->setAngularVelocity(toBt(q * initial.omega_B));
  // Continuous collision detection against tunnelling through thin walls.
  b.vehicle->setCcdMotionThreshold(0.02);
  b.vehicle->setCcdSweptSphereRadius(0.05);
  b.world.addRigidBody(b.vehicle.get());

  if (state_.rotor_speeds_rad_s.size() != model_.rotors.size())
    state_.rotor_speeds_rad_s.assign(model_.rotors.size(),
                                     model_.hoverRotorSpeed(config_.gravity_m_s2));
  commands_rad_s_ = state_.rotor_speeds_rad_s;
  state_.q_W_B = q;
}

VehicleDynamics::~VehicleDynamics() = default;

void VehicleDynamics::setRotorSpeedCommands(const std::vector<double>& speeds_rad_s) {
  assert(speeds_rad_s.size() == model_.rotors.size());
  for (size_t i = 0; i < commands_rad_s_.size() && i < speeds_rad_s.size(); ++i) {
    const double w = speeds_rad_s[i];
    commands_rad_s_[i] = std::isfinite(w) ? std::clamp(w, 0.0, model_.max_rotor_speed_rad_s) : 0.0;
  }
}

bool VehicleDynamics::step(double dt_s) {
  Bullet& b = *bullet_;
  // First-order motor lag, exact discretisation.
  const double alpha = 1.0 - std::exp(-dt_s / model_.motor_time_constant_s);
  Eigen::Vector3d force_B = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque_B = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < model_.rotors.size(); ++i) {
    double& w = state_.rotor_speeds_rad_s[i];
    w += alpha * (commands_rad_s_[i] - w);
    const double thrust_N = model_.thrust_coefficient_Ns2 * w * w;
    const Eigen::Vector3d f(0.0, 0.0, thrust_N);
    force_B += f;
    torque_B += model_.rotors[i].p_B.cross(f);
    torque_B.z() -= model_.rotors[i].spin_direction * model_.moment_coefficient_m * thrust_N;
  }
  torque_B -= model_.angular_drag_coefficient_Nms * state_.omega_B;
  const Eigen::Matrix3d R_W_B = state_.q_W_B.toRotationMatrix();
  Eigen::Vector3d force_W = R_W_B * force_B - model_.linear_drag_coefficient_Ns_m * state_.v_W;
  if (config_.disturbance_force_stddev_N > 0.0) {
    for (int k = 0; k < 3; ++k) force_W[k] += config_.disturbance_force_stddev_N * b.normal(b.rng);
  }
  b.vehicle->applyCentralForce(toBt(force_W));
  b.vehicle->applyTorque(toBt(R_W_B * torque_B));
  b.world.stepSimulation(dt_s, 0);
  time_s_ += dt_s;
  readState();

  // Contacts of the vehicle.
  bool touching = false;
  CollisionEvent deepest;
  deepest.distance_m = config_.contact_distance_m;
  const int manifolds = b.dispatcher.getNumManifolds();
  for (int m = 0; m < manifolds; ++m) {
    const btPersistentManifold* manifold = b.dispatcher.getManifoldByIndexInternal(m);
    const bool vehicle_is_0 = manifold->getBody0() == b.vehicle.get();
    const bool vehicle_is_1 = manifold->getBody1() == b.vehicle.get();
    if (!vehicle_is_0 && !vehicle_is_1) continue;
    const btCollisionObject* other = vehicle_is_0 ? manifold->getBody1() : manifold->getBody0();
    for (int c = 0; c < manifold->getNumContacts(); ++c) {
      const btManifoldPoint& point = manifold->getContactPoint(c);
      if (point.getDistance() > config_.contact_distance_m) continue;
      if (!touching || point.getDistance() < deepest.distance_m) {
        touching = true;
        deepest.distance_m = point.getDistance();
        // normalWorldOnB points from B towards A.
        const Eigen::Vector3d n = fromBt(point.m_normalWorldOnB);
        deepest.p_W =
            fromBt(vehicle_is_0 ? point.getPositionWorldOnB() : point.getPositionWorldOnA());
        deepest.normal_W = vehicle_is_0 ? n : Eigen::Vector3d(-n);
        deepest.with_ground = b.ground_body && other == b.ground_body.get();
      }
    }
  }
  if (touching) {
    deepest.time_s = time_s_;
    last_contact_ = deepest;
  }
  return touching;
}

void VehicleDynamics::readState() {
  const btTransform& T = bullet_->vehicle->getWorldTransform();
  const btQuaternion q = T.getRotation();
  state_.p_W = fromBt(T.getOrigin());
  state_.q_W_B = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized();
  state_.v_W = fromBt(bullet_->vehicle->getLinearVelocity());
  state_.omega_B = state_.q_W_B.conjugate() * fromBt(bullet_->vehicle->getAngularVelocity());
}

}  // namespace sim
}  // namespace active_mvs
