#include <cstdio>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "active_mvs/common/ply.h"

namespace active_mvs {
namespace common {
namespace {

std::string tempPath(const std::string& name) {
  return ::testing::TempDir() + "/active_mvs_test_" + name + ".ply";
}

TEST(Ply, BinaryRoundTripKeepsEveryPart) {
  PlyData d;
  d.comments.push_back("a test\nwith a newline");
  for (int i = 0; i < 5; ++i) {
    d.positions.emplace_back(0.5f * i, -1.25f * i, 3.0f + i);
    d.normals.emplace_back(0.f, 0.f, 1.f);
    d.colors_rgb.push_back({static_cast<std::uint8_t>(10 * i), 20, 255});
  }
  d.vertex_scalars.emplace_back("radius", std::vector<float>{0.1f, 0.2f, 0.3f, 0.4f, 0.5f});
  d.vertex_scalars.emplace_back("weight", std::vector<float>{1, 2, 3, 4, 5});
  d.triangles.push_back({0, 1, 2});
  d.triangles.push_back({2, 3, 4});
  const std::string path = tempPath("roundtrip");
  std::string why;
  ASSERT_TRUE(writePly(path, d, &why)) << why;
  PlyData r;
  ASSERT_TRUE(readPly(path, &r, &why)) << why;
  ASSERT_EQ(r.positions.size(), 5u);
  EXPECT_EQ(r.positions[3], d.positions[3]);
  ASSERT_EQ(r.normals.size(), 5u);
  ASSERT_EQ(r.colors_rgb.size(), 5u);
  EXPECT_EQ(r.colors_rgb[4], d.colors_rgb[4]);
  ASSERT_NE(r.scalar("radius"), nullptr);
  EXPECT_FLOAT_EQ((*r.scalar("radius"))[2], 0.3f);
  ASSERT_NE(r.scalar("weight"), nullptr);
  EXPECT_EQ(r.scalar("nothing"), nullptr);
  ASSERT_EQ(r.triangles.size(), 2u);
  EXPECT_EQ(r.triangles[1], (std::array<std::uint32_t, 3>{2, 3, 4}));
  ASSERT_EQ(r.comments.size(), 1u);
  EXPECT_EQ(r.comments[0], "a test with a newline");
  std::remove(path.c_str());
}

TEST(Ply, AsciiWithPolygonsAndOtherTypes) {
  const std::string text =
      "ply\nformat ascii 1.0\ncomment made by hand\nelement vertex 4\nproperty double x\n"
      "property double y\nproperty double z\nproperty uchar red\nproperty uchar green\n"
      "property uchar blue\nelement face 1\nproperty list uchar uint vertex_index\n"
      "element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
      "0 0 0 255 0 0\n1 0 0 0 255 0\n1 1 0 0 0 255\n0 1 0 9 9 9\n4 0 1 2 3\n0 1\n";
  PlyData d;
  std::string why;
  ASSERT_TRUE(parsePly(text, "quad.ply", &d, &why)) << why;
  ASSERT_EQ(d.positions.size(), 4u);
  EXPECT_TRUE(d.normals.empty());
  ASSERT_EQ(d.colors_rgb.size(), 4u);
  EXPECT_EQ(d.colors_rgb[1][1], 255);
  ASSERT_EQ(d.triangles.size(), 2u);  // the quad as a fan
  EXPECT_EQ(d.triangles[1], (std::array<std::uint32_t, 3>{0, 2, 3}));
}

TEST(Ply, BigEndianBinary) {
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  const float v[3] = {1.5f, -2.0f, 4.25f};
  for (float f : v) {
    unsigned char b[4];
    std::memcpy(b, &f, 4);
    for (int i = 3; i >= 0; --i) bytes.push_back(static_cast<char>(b[i]));
  }
  PlyData d;
  std::string why;
  ASSERT_TRUE(parsePly(bytes, "be.ply", &d, &why)) << why;
  ASSERT_EQ(d.positions.size(), 1u);
  EXPECT_EQ(d.positions[0], Eigen::Vector3f(1.5f, -2.0f, 4.25f));
}

TEST(Ply, MalformedFilesSayWhatAndWhere) {
  PlyData d;
  std::string why;
  EXPECT_FALSE(readPly("/nonexistent/model.ply", &d, &why));
  EXPECT_NE(why.find("cannot open"), std::string::npos) << why;

  EXPECT_FALSE(parsePly("obj\n", "a.ply", &d, &why));
  EXPECT_NE(why.find("header line 1"), std::string::npos) << why;

  EXPECT_FALSE(parsePly("ply\nformat ascii 1.0\nelement vertex 1\nproperty flot x\nend_header\n",
                        "b.ply", &d, &why));
  EXPECT_NE(why.find("header line 4"), std::string::npos) << why;

  EXPECT_FALSE(
      parsePly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "c.ply", &d, &why));
  EXPECT_NE(why.find("end_header"), std::string::npos) << why;

  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  EXPECT_FALSE(parsePly(head + "0 0 0\n1 1 1\n3 0 1 7\n", "d.ply", &d, &why));
  EXPECT_NE(why.find("out of range"), std::string::npos) << why;
  EXPECT_NE(why.find("line 12"), std::string::npos) << why;

  EXPECT_FALSE(parsePly(head + "0 0 0\n1 one 1\n", "e.ply", &d, &why));
  EXPECT_NE(why.find("element vertex 1"), std::string::npos) << why;

  EXPECT_FALSE(parsePly(head + "0 0 0\nnan 1 1\n3 0 1 1\n", "f.ply", &d, &why));
  EXPECT_NE(why.find("non-finite"), std::string::npos) << why;

  // A huge count with a tiny body: refused before allocating.
  EXPECT_FALSE(
      parsePly("ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
               "property float x\nproperty float y\nproperty float z\nend_header\n"
               "abcd",
               "g.ply", &d, &why));
  EXPECT_NE(why.find("truncated"), std::string::npos) << why;

  EXPECT_FALSE(
      parsePly("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
               "h.ply", &d, &why));
  EXPECT_NE(why.find("x, y and z"), std::string::npos) << why;
}

TEST(Ply, WriterRejectsInconsistentData) {
  PlyData d;
  d.positions.emplace_back(0, 0, 0);
  d.normals.emplace_back(0, 0, 1);
  d.normals.emplace_back(0, 0, 1);
  std::string why;
  EXPECT_FALSE(writePly(tempPath("bad"), d, &why));
  EXPECT_NE(why.find("normals"), std::string::npos) << why;
  d.normals.clear();
  d.triangles.push_back({0, 0, 5});
  EXPECT_FALSE(writePly(tempPath("bad"), d, &why));
  EXPECT_NE(why.find("out of range"), std::string::npos) << why;
  d.triangles.clear();
  EXPECT_FALSE(writePly("/nonexistent/dir/x.ply", d, &why));
  EXPECT_NE(why.find("cannot open"), std::string::npos) << why;
}

}  // namespace
}  // namespace common
}  // namespace active_mvs
