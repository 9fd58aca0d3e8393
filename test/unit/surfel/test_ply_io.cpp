#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "active_mvs/surfel/ply_io.h"

namespace s = active_mvs::surfel;

namespace {

std::string tempPath(const char* name) {
  return std::string(::testing::TempDir()) + "/" + name + std::to_string(::getpid()) + ".ply";
}

}  // namespace

TEST(SurfelPly, RoundTripKeepsEveryField) {
  std::vector<s::Surfel> in(3);
  for (int i = 0; i < 3; ++i) {
    in[i].p_W = Eigen::Vector3f(1.5f * i, -2.f, 0.25f + i);
    in[i].n_W = Eigen::Vector3f(0, i == 1 ? 1.f : 0.f, i == 1 ? 0.f : 1.f);
    in[i].rgb = {{static_cast<std::uint8_t>(10 * i), 200, 7}};
    in[i].radius_m = 0.01f * (i + 1);
    in[i].weight = 0.8f + i;
  }
  const std::string path = tempPath("surfels");
  std::string why;
  ASSERT_TRUE(s::writePly(path, in, &why)) << why;
  // Header and count as other tools read them.
  std::ifstream f(path, std::ios::binary);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "ply");
  std::getline(f, line);
  EXPECT_EQ(line, "format binary_little_endian 1.0");
  bool count_ok = false;
  while (std::getline(f, line) && line != "end_header") count_ok |= line == "element vertex 3";
  EXPECT_TRUE(count_ok);
  std::vector<s::Surfel> out;
  ASSERT_TRUE(s::readPly(path, &out, &why)) << why;
  ASSERT_EQ(out.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(out[i].p_W, in[i].p_W);
    EXPECT_EQ(out[i].n_W, in[i].n_W);
    EXPECT_EQ(out[i].rgb, in[i].rgb);
    EXPECT_EQ(out[i].radius_m, in[i].radius_m);
    EXPECT_EQ(out[i].weight, in[i].weight);
  }
  std::remove(path.c_str());
}

TEST(SurfelPly, EmptyMapAndAsciiRead) {
  const std::string path = tempPath("empty");
  std::string why;
  s::SurfelMap map;
  ASSERT_TRUE(s::writePly(path, map, &why)) << why;
  std::vector<s::Surfel> out(5);
  ASSERT_TRUE(s::readPly(path, &out, &why)) << why;
  EXPECT_TRUE(out.empty());
  {
    std::ofstream a(path);
    a << "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
         "property float z\nproperty float weight\nend_header\n1 2 3 0.5\n4 5 6 1.5\n";
  }
  ASSERT_TRUE(s::readPly(path, &out, &why)) << why;
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[1].p_W, Eigen::Vector3f(4, 5, 6));
  EXPECT_EQ(out[1].weight, 1.5f);
  {
    std::ofstream a(path);
    a << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n2\n";
  }
  EXPECT_FALSE(s::readPly(path, &out, &why));
  EXPECT_NE(why.find(path), std::string::npos) << why;  // common::readPly names file and place
  std::remove(path.c_str());
}

TEST(SurfelPly, UnwritablePathGivesAClearError) {
  std::string why;
  EXPECT_FALSE(s::writePly("/nonexistent_dir_amvs/model.ply", std::vector<s::Surfel>(2), &why));
  EXPECT_NE(why.find("cannot open"), std::string::npos) << why;
  EXPECT_NE(why.find("/nonexistent_dir_amvs/model.ply"), std::string::npos) << why;
  std::vector<s::Surfel> out;
  EXPECT_FALSE(s::readPly("/nonexistent_dir_amvs/model.ply", &out, &why));
}
