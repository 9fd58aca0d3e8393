#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "active_mvs/common/atomic_file.h"

namespace c = active_mvs::common;

namespace {

std::string tempDir() {
  char pattern[] = "/tmp/amvs_atomic_XXXXXX";
  const char* dir = mkdtemp(pattern);
  return dir != nullptr ? dir : "";
}

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool exists(const std::string& path) { return access(path.c_str(), F_OK) == 0; }

auto writes(const std::string& text) {
  return [text](std::ostream& out, std::string*) {
    out << text;
    return true;
  };
}

}  // namespace

TEST(AtomicFile, WritesThroughATemporaryFileRenamedIntoPlace) {
  const std::string dir = tempDir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/model.bin";
  std::string why;
  ASSERT_TRUE(c::writeFileAtomically(path, writes("first"), &why)) << why;
  EXPECT_EQ(readAll(path), "first");
  ASSERT_TRUE(c::writeFileAtomically(path, writes("second, longer"), &why)) << why;
  EXPECT_EQ(readAll(path), "second, longer");
  EXPECT_FALSE(exists(path + ".tmp"));
  std::remove(path.c_str());
  rmdir(dir.c_str());
}

TEST(AtomicFile, AFailedWriteKeepsTheOldFileAndSaysWhy) {
  const std::string dir = tempDir();
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/map.bt";
  std::string why;
  ASSERT_TRUE(c::writeFileAtomically(path, writes("the old map"), &why)) << why;
  const auto refuses = [](std::ostream& out, std::string* w) {
    out << "half of it";
    *w = "the writer gave up";
    return false;
  };
  EXPECT_FALSE(c::writeFileAtomically(path, refuses, &why));
  EXPECT_NE(why.find("the writer gave up"), std::string::npos) << why;
  EXPECT_EQ(readAll(path), "the old map");
  EXPECT_FALSE(exists(path + ".tmp"));
  std::remove(path.c_str());
  rmdir(dir.c_str());
}

TEST(AtomicFile, AFullDeviceIsAnErrorNotASuccess) {
  if (!exists("/dev/full")) GTEST_SKIP() << "no /dev/full on this machine";
  std::string why;
  // The device is written in place (a rename over it would replace the device node).
  EXPECT_FALSE(c::writeFileAtomically("/dev/full", writes(std::string(100000, 'x')), &why));
  EXPECT_NE(why.find("No space left on device"), std::string::npos) << why;
  EXPECT_FALSE(c::writeFileAtomically("/dev/full", writes("a few bytes"), &why));
  EXPECT_NE(why.find("No space left on device"), std::string::npos) << why;
  EXPECT_FALSE(exists("/dev/full.tmp"));
}

TEST(AtomicFile, BadPathsNameTheCause) {
  std::string why;
  EXPECT_FALSE(c::writeFileAtomically("/nonexistent_amvs_dir/x.bt", writes("x"), &why));
  EXPECT_NE(why.find("/nonexistent_amvs_dir/x.bt.tmp"), std::string::npos) << why;
  EXPECT_NE(why.find("No such file or directory"), std::string::npos) << why;
  EXPECT_FALSE(c::writeFileAtomically("", writes("x"), &why));
  EXPECT_NE(why.find("no file name"), std::string::npos) << why;
  EXPECT_FALSE(c::writeFileAtomically("/tmp", writes("x"), &why));
  EXPECT_NE(why.find("is a directory"), std::string::npos) << why;
}
