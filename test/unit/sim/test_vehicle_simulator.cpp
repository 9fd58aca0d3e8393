#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/sim/reference_generator.h"
#include "active_mvs/sim/vehicle_simulator.h"

#include "vehicle_test_util.h"

namespace active_mvs {
namespace sim {
namespace {

common::Transform startAt(const Eigen::Vector3d& p_W, double yaw_rad = 0.0) {
  common::Transform T = common::Transform::Identity();
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = p_W;
  return T;
}

Waypoint wp(double x, double y, double z, double yaw = 0.0) {
  Waypoint w;
  w.p_W = Eigen::Vector3d(x, y, z);
  w.yaw_rad = yaw;
  return w;
}

double yawOf(const VehicleState& s) {
  const Eigen::Vector3d x = s.q_W_B * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

void run(VehicleSimulator* sim, double seconds) {
  const uint64_t n = static_cast<uint64_t>(std::llround(seconds / sim->dt_s()));
  for (uint64_t i = 0; i < n; ++i) sim->step();
}

TEST(VehicleSimulator, HoversInPlace) {
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), CollisionMesh(),
                       startAt({1, 2, 3}, 0.5));
  run(&sim, 3.0);
  EXPECT_LT((sim.state().p_W - Eigen::Vector3d(1, 2, 3)).norm(), 0.005);
  EXPECT_NEAR(yawOf(sim.state()), 0.5, 1e-3);
  EXPECT_EQ(sim.ticks(), 600u);
  EXPECT_DOUBLE_EQ(sim.time_s(), 3.0);
}

TEST(VehicleSimulator, StepResponseRespectsTheSpeedLimitAndArrives) {
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), CollisionMesh(),
                       startAt({0, 0, 2}));
  std::string why;
  ASSERT_TRUE(sim.setTrajectory({wp(2, 0, 2)}, &why)) << why;
  double max_speed = 0.0, max_overshoot = 0.0;
  for (int i = 0; i < 200 * 8; ++i) {
    sim.step();
    max_speed = std::max(max_speed, sim.state().v_W.norm());
    max_overshoot = std::max(max_overshoot, sim.state().p_W.x() - 2.0);
  }
  EXPECT_LT(max_speed, 0.5 * 1.05);
  EXPECT_GT(max_speed, 0.45);  // it does use the allowed speed
  EXPECT_LT(max_overshoot, 0.02);
  EXPECT_TRUE(sim.trajectoryFinished());
  EXPECT_LT((sim.state().p_W - Eigen::Vector3d(2, 0, 2)).norm(), 0.02);
}

TEST(VehicleSimulator, ControllerConvergesFromADisturbedState) {
  // Start 25 degrees rolled and pitched and moving; hold at the start point.
  common::Transform T = startAt({0, 0, 3});
  T.linear() = (Eigen::AngleAxisd(0.45, Eigen::Vector3d(1, 1, 0).normalized())).toRotationMatrix();
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), CollisionMesh(), T);
  std::string why;
  ASSERT_TRUE(sim.setTrajectory({wp(0, 0, 3, 0.0)}, &why)) << why;
  run(&sim, 4.0);
  EXPECT_LT((sim.state().p_W - Eigen::Vector3d(0, 0, 3)).norm(), 0.03);
  EXPECT_LT(sim.state().v_W.norm(), 0.02);
  const Eigen::Vector3d z_B = sim.state().q_W_B * Eigen::Vector3d::UnitZ();
  EXPECT_GT(z_B.z(), std::cos(0.01));
}

TEST(VehicleSimulator, YawRateIsLimited) {
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), CollisionMesh(),
                       startAt({0, 0, 2}));
  std::string why;
  ASSERT_TRUE(sim.setTrajectory({wp(0, 0, 2, 1.2)}, &why)) << why;
  double max_rate = 0.0;
  for (int i = 0; i < 200 * 9; ++i) {
    sim.step();
    max_rate = std::max(max_rate, std::abs(sim.state().omega_B.z()));
  }
  EXPECT_LT(max_rate, 0.25 * 1.1);
  EXPECT_NEAR(yawOf(sim.state()), 1.2, 0.01);
}

TEST(VehicleSimulator, RejectsBadTrajectoriesAndHolds) {
  VehicleSimulator::Config config;
  config.command_bounds_W =
      Eigen::AlignedBox3d(Eigen::Vector3d(-5, -5, 0), Eigen::Vector3d(5, 5, 5));
  VehicleSimulator sim(loadTestVehicleModel(), config, CollisionMesh(), startAt({0, 0, 2}));
  std::string why;
  // Fly towards (3, 0, 2), then send bad trajectories mid-flight: each one stops it.
  ASSERT_TRUE(sim.setTrajectory({wp(3, 0, 2)}, &why)) << why;
  run(&sim, 3.0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(sim.setTrajectory({}, &why));
  EXPECT_NE(why.find("empty"), std::string::npos) << why;
  EXPECT_FALSE(sim.setTrajectory({wp(1, 1, 2), wp(1, nan, 2)}, &why));
  EXPECT_NE(why.find("point 1"), std::string::npos) << why;
  EXPECT_FALSE(sim.setTrajectory({wp(1, 1, 2), wp(1, 1, 2, nan)}, &why));
  EXPECT_FALSE(sim.setTrajectory({wp(1, 1, 2), wp(9, 1, 2)}, &why));
  EXPECT_NE(why.find("outside the bounding box"), std::string::npos) << why;
  EXPECT_EQ(sim.rejectedTrajectories(), 4u);
  EXPECT_EQ(sim.acceptedTrajectories(), 1u);
  const Eigen::Vector3d p_hold = sim.state().p_W;
  run(&sim, 4.0);
  // It held (stopping from <= 0.5 m/s), it did not go on to x = 3.
  EXPECT_LT((sim.state().p_W - p_hold).norm(), 0.15);
  EXPECT_LT(sim.state().p_W.x(), 2.5);
  EXPECT_LT(sim.state().v_W.norm(), 0.02);
}

TEST(VehicleSimulator, CollisionIsReportedAndTheVehicleStaysOutside) {
  CollisionMesh wall;
  wall.vertices_W = {{2.f, -5.f, 0.f}, {2.f, 5.f, 0.f}, {2.f, 5.f, 5.f}, {2.f, -5.f, 5.f}};
  wall.triangles = {{0, 1, 2}, {0, 2, 3}};
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), wall,
                       startAt({0, 0, 2}));
  std::string why;
  ASSERT_TRUE(sim.setTrajectory({wp(4, 0, 2)}, &why)) << why;
  for (int i = 0; i < 200 * 12; ++i) {
    sim.step();
    ASSERT_LT(sim.state().p_W.x(), 2.0 - 0.25);
  }
  ASSERT_TRUE(sim.collided());
  EXPECT_NEAR(sim.firstCollision().p_W.x(), 2.0, 0.02);
  EXPECT_GT(sim.firstCollision().time_s, 2.0);
  EXPECT_FALSE(sim.setTrajectory({wp(0, 0, 2)}, &why));  // mission failed: holds
}

TEST(VehicleSimulator, TakesOffFromTheGroundWithoutACollision) {
  // Resting on the ground plane (cylinder half length 0.08 m), then told to climb.
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), CollisionMesh(),
                       startAt({0, 0, 0.08}));
  run(&sim, 1.0);
  std::string why;
  ASSERT_TRUE(sim.setTrajectory({wp(0, 0, 1.5)}, &why)) << why;
  run(&sim, 6.0);
  EXPECT_FALSE(sim.collided());
  EXPECT_LT((sim.state().p_W - Eigen::Vector3d(0, 0, 1.5)).norm(), 0.03);
  // Touching the ground again once airborne is a collision.
  ASSERT_TRUE(sim.setTrajectory({wp(0, 0, 0.0)}, &why)) << why;
  run(&sim, 6.0);
  EXPECT_TRUE(sim.collided());
  EXPECT_TRUE(sim.firstCollision().with_ground);
}

// Same trajectory and seed (with a random disturbance): bit-identical poses; another seed differs.
TEST(VehicleSimulator, DeterministicForTheSameSeed) {
  auto fly = [](uint64_t seed) {
    VehicleSimulator::Config config;
    config.dynamics.disturbance_force_stddev_N = 0.3;
    config.dynamics.seed = seed;
    VehicleSimulator sim(loadTestVehicleModel(), config, CollisionMesh(), startAt({0, 0, 2}));
    std::string why;
    EXPECT_TRUE(sim.setTrajectory({wp(1, 0, 2), wp(1, 1, 2.5, 1.0), wp(0, 1, 2)}, &why));
    std::vector<double> poses;
    for (int i = 0; i < 200 * 5; ++i) {
      sim.step();
      const VehicleState& s = sim.state();
      poses.insert(poses.end(), {s.p_W.x(), s.p_W.y(), s.p_W.z(), s.q_W_B.w(), s.q_W_B.x(),
                                 s.q_W_B.y(), s.q_W_B.z()});
    }
    return poses;
  };
  const std::vector<double> a = fly(7), b = fly(7), c = fly(8);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
  EXPECT_NE(std::memcmp(a.data(), c.data(), a.size() * sizeof(double)), 0);
}

TEST(ReferenceGenerator, LawnMowerStaysWithinTheLimits) {
  ReferenceGenerator::Config config;
  ReferenceGenerator gen(config);
  FlatReference start;
  start.p_W = Eigen::Vector3d(0, 0, 2);
  std::vector<Waypoint> path = {wp(4, 0, 2, 0.0), wp(4, 1, 2, 1.57), wp(0, 1, 2, 3.14),
                                wp(0, 2, 2.5, 3.14)};
  // A dense collinear run: it must not stop at every point.
  for (int i = 1; i <= 10; ++i) path.push_back(wp(0.4 * i, 2, 2.5, 3.14));
  gen.follow(10.0, start, path);
  double max_speed = 0, max_rate = 0, max_jump = 0;
  FlatReference prev = gen.sample(10.0);
  EXPECT_LT((prev.p_W - start.p_W).norm(), 1e-12);
  for (double t = 10.0; t <= gen.endTime() + 1.0; t += 0.005) {
    const FlatReference r = gen.sample(t);
    max_speed = std::max(max_speed, r.v_W.norm());
    max_rate = std::max(max_rate, std::abs(r.yaw_rate_rad_s));
    max_jump = std::max(max_jump, (r.p_W - prev.p_W).norm());
    prev = r;
  }
  EXPECT_LE(max_speed, 0.5 + 1e-9);
  EXPECT_LE(max_rate, 0.25 + 1e-9);
  EXPECT_LE(max_jump, 0.5 * 0.005 + 1e-9);  // continuous
  EXPECT_GT(max_speed, 0.49);
  EXPECT_LT((gen.sample(gen.endTime()).p_W - Eigen::Vector3d(4, 2, 2.5)).norm(), 1e-9);
  // The collinear run (4 m at 0.5 m/s) takes about 8 s plus the ramps, not 10 stops.
  const double t_run_start = gen.endTime() - 4.0 / 0.5 - 2 * 0.5 / config.max_acceleration_m_s2;
  EXPECT_GT(gen.sample(t_run_start + 4.0).v_W.norm(), 0.49);
}

TEST(VehicleSimulator, ReplanningFromTheCurrentPositionKeepsTheSpeed) {
  VehicleSimulator sim(loadTestVehicleModel(), VehicleSimulator::Config(), CollisionMesh(),
                       startAt({0, 0, 2}));
  std::string why;
  ASSERT_TRUE(sim.setTrajectory({wp(6, 0, 2)}, &why)) << why;
  run(&sim, 5.0);
  ASSERT_GT(sim.state().v_W.x(), 0.45);
  // A planner's new trajectory starts where the vehicle is (slightly behind the reference).
  ASSERT_TRUE(sim.setTrajectory({wp(sim.state().p_W.x(), 0, 2), wp(6, 1, 2)}, &why)) << why;
  double min_speed = 1.0;
  for (int i = 0; i < 200; ++i) {
    sim.step();
    min_speed = std::min(min_speed, sim.state().v_W.norm());
  }
  EXPECT_GT(min_speed, 0.4);
}

TEST(LockstepGate, PausesWhenTooFarBehind) {
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 2;
  LockstepGate gate(config);
  EXPECT_TRUE(gate.mayAdvance());
  gate.keyframePublished(0);
  gate.keyframePublished(1);
  EXPECT_TRUE(gate.mayAdvance());
  gate.keyframePublished(2);
  EXPECT_FALSE(gate.mayAdvance());
  EXPECT_TRUE(gate.keyframeAcknowledged(0));
  EXPECT_TRUE(gate.mayAdvance());
  EXPECT_EQ(gate.pending(), 2u);
  // Each keyframe needs its own ack, in any order.
  EXPECT_TRUE(gate.keyframeAcknowledged(2));
  EXPECT_EQ(gate.pending(), 1u);
  EXPECT_TRUE(gate.keyframeAcknowledged(1));
  EXPECT_EQ(gate.pending(), 0u);
  EXPECT_EQ(gate.unmatchedAcks(), 0u);
  EXPECT_TRUE(gate.mayRenderImage());  // image gating is off by default
  config.enabled = false;
  LockstepGate off(config);
  for (uint32_t i = 0; i < 10; ++i) off.keyframePublished(i);
  EXPECT_TRUE(off.mayAdvance());
}

// Issue 15 #1: one ack of a large id switched the gate off for the rest of the run (every
// id below the largest ack counted as done). Only ids the gate has seen move it.
TEST(LockstepGate, AnAckFarAheadOfWhatWasPublishedReleasesNothing) {
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 1;
  LockstepGate gate(config);
  gate.keyframePublished(0);
  gate.keyframePublished(1);
  EXPECT_FALSE(gate.keyframeAcknowledged(1000));
  EXPECT_EQ(gate.pending(), 2u);
  EXPECT_FALSE(gate.mayAdvance());
  EXPECT_EQ(gate.unmatchedAcks(), 1u);
  // Later keyframes below the stray id still hold the gate.
  EXPECT_TRUE(gate.keyframeAcknowledged(0));
  EXPECT_TRUE(gate.keyframeAcknowledged(1));
  for (uint32_t id = 2; id < 4; ++id) gate.keyframePublished(id);
  EXPECT_EQ(gate.pending(), 2u);
  EXPECT_FALSE(gate.mayAdvance());
}

TEST(LockstepGate, AnUnknownIdMovesNothing) {
  // The reported case: a keyframe id 0xFFFFFFFF nobody published, then a normal flight.
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 2;
  LockstepGate gate(config);
  for (uint32_t id = 0; id < 3; ++id) gate.keyframePublished(id);
  EXPECT_FALSE(gate.keyframeAcknowledged(0xFFFFFFFFu));
  EXPECT_EQ(gate.pending(), 3u);
  EXPECT_FALSE(gate.mayAdvance());
  EXPECT_TRUE(gate.keyframeAcknowledged(0));
  for (uint32_t id = 3; id < 40; ++id) {
    gate.keyframePublished(id);
    EXPECT_EQ(gate.pending(), 3u) << id;
    EXPECT_FALSE(gate.mayAdvance()) << id;
    EXPECT_TRUE(gate.keyframeAcknowledged(id - 2)) << id;
  }
  EXPECT_EQ(gate.unmatchedAcks(), 1u);
}

TEST(LockstepGate, ARejectedKeyframeAcknowledgesOnlyItself) {
  // depth_node acks a keyframe it rejects (e.g. a stray id 0xFFFFFFFF that did come on
  // slam/keyframe): that ack must not cover the keyframes seen before it.
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 1;
  LockstepGate gate(config);
  gate.keyframePublished(7);
  gate.keyframePublished(8);
  gate.keyframePublished(0xFFFFFFFFu);
  EXPECT_TRUE(gate.keyframeAcknowledged(0xFFFFFFFFu));
  EXPECT_EQ(gate.pending(), 2u);
  EXPECT_FALSE(gate.mayAdvance());
  // A later good keyframe with a lower id, acked, does not cover the earlier ones either.
  gate.keyframePublished(9);
  EXPECT_TRUE(gate.keyframeAcknowledged(9));
  EXPECT_EQ(gate.pending(), 2u);
  // A repeated id (depth_node rejects the duplicate and acks it too): one ack per message.
  gate.keyframePublished(8);
  EXPECT_TRUE(gate.keyframeAcknowledged(8));
  EXPECT_EQ(gate.pending(), 2u);
  EXPECT_TRUE(gate.keyframeAcknowledged(8));
  EXPECT_TRUE(gate.keyframeAcknowledged(7));
  EXPECT_EQ(gate.pending(), 0u);
}

TEST(LockstepGate, IdsRestartingAtZeroHoldTheGate) {
  // A SLAM node that starts again counts from 0: its keyframes are new keyframes.
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 1;
  LockstepGate gate(config);
  for (uint32_t id = 0; id < 50; ++id) {
    gate.keyframePublished(id);
    EXPECT_TRUE(gate.keyframeAcknowledged(id));
  }
  gate.keyframePublished(0);
  gate.keyframePublished(1);
  EXPECT_EQ(gate.pending(), 2u);
  EXPECT_FALSE(gate.mayAdvance());
  EXPECT_TRUE(gate.keyframeAcknowledged(0));
  EXPECT_TRUE(gate.mayAdvance());
  EXPECT_TRUE(gate.keyframeAcknowledged(1));
  EXPECT_EQ(gate.pending(), 0u);
  EXPECT_EQ(gate.unmatchedAcks(), 0u);
}

TEST(LockstepGate, AnAckThatOvertakesItsKeyframeCounts) {
  // slam/keyframe and depth/ack come over separate connections: the ack may be read first.
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 0;
  LockstepGate gate(config);
  EXPECT_FALSE(gate.keyframeAcknowledged(5));
  gate.keyframePublished(5);
  EXPECT_EQ(gate.pending(), 0u);
  EXPECT_TRUE(gate.mayAdvance());
  // Used once: the next keyframe with that id pends.
  gate.keyframePublished(5);
  EXPECT_EQ(gate.pending(), 1u);
  // At most kMaxEarlyAcks are kept, the oldest forgotten first.
  EXPECT_TRUE(gate.keyframeAcknowledged(5));
  for (uint32_t id = 100; id < 100 + LockstepGate::kMaxEarlyAcks + 1; ++id)
    EXPECT_FALSE(gate.keyframeAcknowledged(id));
  gate.keyframePublished(100);  // forgotten: pends
  EXPECT_EQ(gate.pending(), 1u);
  gate.keyframePublished(101);  // still kept: does not
  EXPECT_EQ(gate.pending(), 1u);
}

TEST(LockstepGate, WaitsForSlamOnImagesWhenAsked) {
  LockstepGate::Config config;
  config.enabled = true;
  config.max_images_ahead = 2;
  LockstepGate gate(config);
  EXPECT_TRUE(gate.mayRenderImage());
  gate.imagePublished(100);
  // Until SLAM has reported its first image, that one alone may be ahead.
  EXPECT_FALSE(gate.mayRenderImage());
  gate.imageProcessed(100);
  EXPECT_TRUE(gate.mayRenderImage());
  gate.imagePublished(200);
  EXPECT_TRUE(gate.mayRenderImage());
  gate.imagePublished(300);
  EXPECT_FALSE(gate.mayRenderImage());
  gate.imageProcessed(250);  // covers the first one only
  EXPECT_TRUE(gate.mayRenderImage());
  EXPECT_EQ(gate.imagesAhead(), 1u);
  gate.imageProcessed(300);
  EXPECT_EQ(gate.imagesAhead(), 0u);
}

TEST(LockstepGate, WaitsForThePlannerAndItsTrajectories) {
  LockstepGate::Config config;
  config.enabled = true;
  config.max_planner_images_behind = 2;
  LockstepGate gate(config);
  EXPECT_TRUE(gate.plannerGated());
  // Nothing is rendered before the planner says it is ready.
  EXPECT_FALSE(gate.mayRenderImage());
  gate.plannerProcessed(0, 0);
  EXPECT_TRUE(gate.mayRenderImage());
  gate.imagePublished(100);
  EXPECT_TRUE(gate.mayRenderImage());
  gate.imagePublished(200);
  EXPECT_FALSE(gate.mayRenderImage());  // two images the planner has not answered
  EXPECT_EQ(gate.plannerImagesBehind(), 2u);
  // The planner answered image 100 with a trajectory: the gate waits for its arrival (the
  // ack and the trajectory come over separate connections).
  gate.plannerProcessed(100, 1);
  EXPECT_EQ(gate.plannerImagesBehind(), 1u);
  EXPECT_EQ(gate.trajectoriesInFlight(), 1u);
  EXPECT_FALSE(gate.mayRenderImage());
  gate.trajectoryReceived();
  EXPECT_TRUE(gate.mayRenderImage());
  // A late ack of an older stamp moves nothing back.
  gate.plannerProcessed(50, 0);
  EXPECT_EQ(gate.trajectoriesInFlight(), 0u);
  EXPECT_EQ(gate.plannerImagesBehind(), 1u);
  // A trajectory answering the pose of stamp S takes effect two frames later, the frame the
  // simulator cannot render before it has the trajectory.
  EXPECT_EQ(gate.trajectoryApplyTime(100, 100), 300u);
  // The timeout override lets everything go.
  gate.plannerProcessed(200, 5);
  EXPECT_FALSE(gate.mayRenderImage());
  gate.releaseAll();
  EXPECT_TRUE(gate.mayRenderImage());
  // Off: no wait, and a trajectory takes effect at once.
  LockstepGate off(LockstepGate::Config{true, 2, 0, 0});
  EXPECT_FALSE(off.plannerGated());
  EXPECT_TRUE(off.mayRenderImage());
  EXPECT_EQ(off.trajectoryApplyTime(100, 100), 100u);
}

TEST(LockstepGate, AnOverrideAtTheStartLetsImagesAhead) {
  LockstepGate::Config config;
  config.enabled = true;
  config.max_images_ahead = 2;
  LockstepGate gate(config);
  gate.imagePublished(100);
  EXPECT_FALSE(gate.mayRenderImage());
  gate.releaseAll();  // the timeout override: the first image counts as reported
  gate.imagePublished(200);
  EXPECT_TRUE(gate.mayRenderImage());
}

TEST(LockstepGate, TimeoutOverrideReleasesOnceAndTheGateGoesOn) {
  // What mav_simulator does when lockstep/timeout_s passes without an acknowledgement.
  LockstepGate::Config config;
  config.enabled = true;
  config.max_keyframes_behind = 1;
  config.max_images_ahead = 1;
  LockstepGate gate(config);
  gate.keyframePublished(0);
  gate.keyframeAcknowledged(0);
  gate.keyframePublished(1);
  gate.keyframePublished(2);
  gate.imagePublished(100);
  EXPECT_FALSE(gate.mayAdvance());
  EXPECT_FALSE(gate.mayRenderImage());
  gate.releaseAll();
  EXPECT_EQ(gate.pending(), 0u);
  EXPECT_EQ(gate.imagesAhead(), 0u);
  EXPECT_TRUE(gate.mayAdvance());
  EXPECT_TRUE(gate.mayRenderImage());
  // The late ack of a released keyframe releases nothing.
  EXPECT_FALSE(gate.keyframeAcknowledged(1));
  EXPECT_EQ(gate.pending(), 0u);
  // The override is not lockstep switched off: new keyframes and images hold it again.
  gate.keyframePublished(3);
  EXPECT_TRUE(gate.mayAdvance());
  gate.keyframePublished(4);
  EXPECT_FALSE(gate.mayAdvance());
  gate.imagePublished(200);
  EXPECT_FALSE(gate.mayRenderImage());
  gate.keyframeAcknowledged(4);
  gate.imageProcessed(200);
  EXPECT_TRUE(gate.mayAdvance());
  EXPECT_TRUE(gate.mayRenderImage());
}

}  // namespace
}  // namespace sim
}  // namespace active_mvs
