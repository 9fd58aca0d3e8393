// scripts/bench dynamics [--seed N] [--disturbance_N F]: physics and control without
// rendering. Flies a 0.5 m/s lawn-mower (4 rows of 10 m, 2 m apart, 3 m up) twice with the
// same seed, and reports the real-time factor (sim s / wall s of stepping, median of the
// runs), the RMS tracking error against the time-parameterised reference, the RMS distance
// to the commanded polyline, and whether the two runs gave bit-identical poses.
// Last line: `dynamics: real_time_factor=... rms_error_m=... deterministic=1`.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "active_mvs/sim/vehicle_simulator.h"

using active_mvs::sim::VehicleModel;
using active_mvs::sim::VehicleSimulator;
using active_mvs::sim::Waypoint;

namespace {

struct RunResult {
  double wall_s = 0.0;
  double sim_s = 0.0;
  double rms_error_m = 0.0;
  double max_error_m = 0.0;
  double rms_path_error_m = 0.0;
  double max_speed_m_s = 0.0;
  std::vector<double> poses;
};

double distanceToPolyline(const Eigen::Vector3d& p, const std::vector<Eigen::Vector3d>& line) {
  double best = 1e9;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Eigen::Vector3d d = line[i + 1] - line[i];
    const double s = std::clamp((p - line[i]).dot(d) / d.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (line[i] + s * d - p).norm());
  }
  return best;
}

RunResult fly(const VehicleModel& model, uint64_t seed, double disturbance_N) {
  VehicleSimulator::Config config;
  config.dynamics.seed = seed;
  config.dynamics.disturbance_force_stddev_N = disturbance_N;
  const Eigen::Vector3d start(0, 0, 3);
  active_mvs::common::Transform T = active_mvs::common::Transform::Identity();
  T.translation() = start;
  VehicleSimulator sim(model, config, active_mvs::sim::CollisionMesh(), T);
  std::vector<Eigen::Vector3d> line{start};
  std::vector<Waypoint> waypoints;
  for (int row = 0; row < 4; ++row) {
    const double y = 2.0 * row;
    const double x0 = row % 2 == 0 ? 0.0 : 10.0, x1 = 10.0 - x0;
    for (double x : {x0, x1}) {
      if (row == 0 && x == x0) continue;
      Waypoint w;
      w.p_W = Eigen::Vector3d(x, y, 3.0);
      waypoints.push_back(w);
      line.push_back(w.p_W);
    }
  }
  std::string why;
  if (!sim.setTrajectory(waypoints, &why)) {
    std::fprintf(stderr, "bench dynamics: trajectory rejected: %s\n", why.c_str());
    std::exit(1);
  }
  RunResult r;
  double sum2 = 0.0, path2 = 0.0;
  uint64_t n = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (!sim.trajectoryFinished() || sim.state().v_W.norm() > 0.01) {
    sim.step();
    const auto& s = sim.state();
    const double e = (s.p_W - sim.reference().p_W).norm();
    sum2 += e * e;
    path2 += std::pow(distanceToPolyline(s.p_W, line), 2);
    r.max_error_m = std::max(r.max_error_m, e);
    r.max_speed_m_s = std::max(r.max_speed_m_s, s.v_W.norm());
    ++n;
    r.poses.insert(r.poses.end(), {s.p_W.x(), s.p_W.y(), s.p_W.z(), s.q_W_B.w(), s.q_W_B.x(),
                                   s.q_W_B.y(), s.q_W_B.z()});
    if (sim.time_s() > 600.0) break;
  }
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.sim_s = sim.time_s();
  r.rms_error_m = std::sqrt(sum2 / std::max<uint64_t>(n, 1));
  r.rms_path_error_m = std::sqrt(path2 / std::max<uint64_t>(n, 1));
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  uint64_t seed = 1;
  double disturbance_N = 0.1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--seed") == 0)
      seed = std::strtoull(argv[i + 1], nullptr, 10);
    else if (std::strcmp(argv[i], "--disturbance_N") == 0)
      disturbance_N = std::atof(argv[i + 1]);
  }
  VehicleModel model;
  std::string why;
  const std::string urdf = std::string(AMVS_URDF_DIR) + "/hexacopter.urdf";
  if (!active_mvs::sim::loadVehicleModelFromUrdfFile(urdf, &model, &why)) {
    std::fprintf(stderr, "bench dynamics: %s\n", why.c_str());
    return 1;
  }
  std::vector<RunResult> runs;
  for (int i = 0; i < 3; ++i) runs.push_back(fly(model, seed, disturbance_N));
  const bool deterministic = runs[0].poses.size() == runs[1].poses.size() &&
                             std::memcmp(runs[0].poses.data(), runs[1].poses.data(),
                                         runs[0].poses.size() * sizeof(double)) == 0 &&
                             runs[0].poses.size() == runs[2].poses.size() &&
                             std::memcmp(runs[0].poses.data(), runs[2].poses.data(),
                                         runs[0].poses.size() * sizeof(double)) == 0;
  std::vector<double> rtf;
  for (const RunResult& r : runs) rtf.push_back(r.sim_s / r.wall_s);
  std::sort(rtf.begin(), rtf.end());
  const RunResult& r = runs[0];
  std::printf(
      "lawn-mower: 4 rows x 10 m, 2 m apart, at 3 m; physics %.0f Hz; seed %llu, disturbance %.2f "
      "N\n",
      VehicleSimulator::Config().physics_rate_hz, static_cast<unsigned long long>(seed),
      disturbance_N);
  std::printf("sim time %.1f s, wall %.3f s per run (median of 3), max speed %.3f m/s\n", r.sim_s,
              r.sim_s / rtf[1], r.max_speed_m_s);
  std::printf(
      "tracking error: rms %.4f m, max %.4f m; distance to the commanded path: rms %.4f m\n",
      r.rms_error_m, r.max_error_m, r.rms_path_error_m);
  std::printf(
      "dynamics: real_time_factor=%.1f rms_error_m=%.4f max_error_m=%.4f rms_path_error_m=%.4f "
      "max_speed_m_s=%.3f deterministic=%d\n",
      rtf[1], r.rms_error_m, r.max_error_m, r.rms_path_error_m, r.max_speed_m_s,
      deterministic ? 1 : 0);
  return 0;
}
