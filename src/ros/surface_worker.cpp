#include "active_mvs/ros/surface_worker.h"

#include <utility>
#include <vector>

#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/surfel/surfel.h"

namespace active_mvs {

SurfaceWorker::SurfaceWorker(const planning::TargetSurfaceExtractor::Config& config)
    : extractor_(config), thread_(&SurfaceWorker::run, this) {}

SurfaceWorker::~SurfaceWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  thread_.join();
}

bool SurfaceWorker::busy() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return working_ || queued_ != nullptr;
}

void SurfaceWorker::submit(const sensor_msgs::PointCloud2ConstPtr& cloud) {
  if (!cloud) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queued_ = cloud;
  }
  wake_.notify_all();
}

bool SurfaceWorker::latest(std::uint64_t serial, Output* out) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (output_.serial <= serial) return false;
  *out = output_;
  return true;
}

void SurfaceWorker::run() {
  for (;;) {
    sensor_msgs::PointCloud2ConstPtr cloud;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stop_ || queued_ != nullptr; });
      if (stop_) return;
      cloud = std::move(queued_);
      queued_.reset();
      working_ = true;
    }
    Output out;
    out.cloud_points = static_cast<std::size_t>(cloud->width) * cloud->height;
    std::vector<surfel::Surfel> surfels;
    std::string why;
    if (ros_conv::surfelsFromCloud(*cloud, &surfels, &why)) {
      cloud.reset();  // the cloud can be large: free it before Poisson
      try {
        out.result = extractor_.extract(surfels);
      } catch (const std::exception& ex) {
        out.result = planning::TargetSurfaceExtractor::Result();
        out.result.message = std::string("target surface extraction failed: ") + ex.what();
      }
    } else {
      out.result.message = "surfel/surfels does not convert: " + why;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    out.serial = output_.serial + 1;
    output_ = std::move(out);
    working_ = false;
  }
}

}  // namespace active_mvs
