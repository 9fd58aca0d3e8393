// Tests of common/validation.h, the one way Config::isValid reports a broken constraint.
#include <gtest/gtest.h>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/validation.h"

namespace c = active_mvs::common;

TEST(Validation, InvalidNamesTheReasonAndToleratesANullWhy) {
  std::string why = "old";
  EXPECT_FALSE(c::invalid(&why, "rate_hz must be > 0"));
  EXPECT_EQ(why, "rate_hz must be > 0");
  EXPECT_FALSE(c::invalid(nullptr, "rate_hz must be > 0"));
  // A core check through it: the verdict alone with a null why.
  const c::PinholeCamera bad(0, 10, 5, 5, 2, 2);
  EXPECT_FALSE(bad.isValid(nullptr));
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_FALSE(why.empty());
}
