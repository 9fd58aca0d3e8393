/// \file
/// SurfaceWorker: planner_node's background thread for the tentative surface (PAPER.md V.B):
/// it converts a surfel cloud (surfel/surfels) and runs planning::TargetSurfaceExtractor on
/// it off the ROS callback thread, so that the Poisson rebuild (seconds on a large model)
/// never blocks the flight. One cloud at a time; the newest result replaces the last.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <sensor_msgs/PointCloud2.h>

#include "active_mvs/planning/target_surface.h"

namespace active_mvs {

class SurfaceWorker {
 public:
  /// A finished extraction and the size of the cloud it was built from.
  struct Output {
    planning::TargetSurfaceExtractor::Result result;
    std::size_t cloud_points = 0;
    std::uint64_t serial = 0;  ///< 1 for the first result, then counting
  };

  /// Throws std::invalid_argument for a bad extractor config.
  explicit SurfaceWorker(const planning::TargetSurfaceExtractor::Config& config);
  ~SurfaceWorker();
  SurfaceWorker(const SurfaceWorker&) = delete;
  SurfaceWorker& operator=(const SurfaceWorker&) = delete;

  /// True while a cloud is queued or being processed.
  bool busy() const;
  /// Queues the cloud (replacing a queued one that has not started). A cloud that does not
  /// convert gives a result with ok false and the reason.
  void submit(const sensor_msgs::PointCloud2ConstPtr& cloud);
  /// The newest output if it is newer than `serial` (then true).
  bool latest(std::uint64_t serial, Output* out) const;

 private:
  void run();

  planning::TargetSurfaceExtractor extractor_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  sensor_msgs::PointCloud2ConstPtr queued_;
  bool working_ = false;
  bool stop_ = false;
  Output output_;
  std::thread thread_;
};

}  // namespace active_mvs
