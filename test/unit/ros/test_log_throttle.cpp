#include <gtest/gtest.h>

#include "active_mvs/ros/log_throttle.h"

using active_mvs::ros_log::WallThrottle;

TEST(WallThrottle, LetsOneLineThroughPerPeriod) {
  WallThrottle t;
  EXPECT_TRUE(t.allow(5.0, 100.0));  // the first always
  EXPECT_FALSE(t.allow(5.0, 100.0));
  EXPECT_FALSE(t.allow(5.0, 104.9));
  EXPECT_TRUE(t.allow(5.0, 105.0));
  EXPECT_FALSE(t.allow(5.0, 107.0));  // counted from the last line let through
  EXPECT_TRUE(t.allow(5.0, 110.0));
}

TEST(WallThrottle, ZeroPeriodLetsEveryLineThrough) {
  WallThrottle t;
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(t.allow(0.0, 42.0));
}

TEST(WallThrottle, TheMacroCountsWallTimeNotTheSimulatedClock) {
  // With the simulated clock stopped (ros::Time set by hand and never advanced), a line of
  // ROS_WARN_STREAM_THROTTLE would be said once; this one is said again after its period.
  ros::Time::init();
  ros::Time::setNow(ros::Time(1000.0));
  int said = 0;
#define AMVS_TEST_COUNT_LINE(args) (said += (args))
  for (int i = 0; i < 3; ++i) {
    AMVS_LOG_STREAM_THROTTLE_WALL(AMVS_TEST_COUNT_LINE, 0.05, 1);
    AMVS_LOG_STREAM_THROTTLE_WALL(AMVS_TEST_COUNT_LINE, 60.0, 100);  // once in the minute
    ros::WallDuration(0.06).sleep();
  }
#undef AMVS_TEST_COUNT_LINE
  EXPECT_EQ(said, 3 + 100);
}
