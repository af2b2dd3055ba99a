// Behaviour of atomic file replacement and whole-file reads.
#include "rt/atomic_file.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

namespace scooter::rt {
namespace {

namespace fs = std::filesystem;

class AtomicFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("scooter_atomic_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::size_t entries() const {
    return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir_), {}));
  }
  fs::path dir_;
};

TEST_F(AtomicFileTest, WritesAndReadsBackTheSameBytes) {
  const std::vector<uint8_t> bytes = {0, 1, 2, 255, 128, 7};
  const std::string path = (dir_ / "map.bin").string();
  write_file_atomically(path, bytes);
  EXPECT_EQ(read_file(path), bytes);
  EXPECT_EQ(entries(), 1u);  // no temporary left behind
}

TEST_F(AtomicFileTest, ReplacesAnExistingFileWhole) {
  const std::string path = (dir_ / "map.bin").string();
  write_file_atomically(path, std::vector<uint8_t>(100000, 1));
  write_file_atomically(path, std::vector<uint8_t>{9, 9});
  EXPECT_EQ(read_file(path), (std::vector<uint8_t>{9, 9}));
  EXPECT_EQ(entries(), 1u);
}

TEST_F(AtomicFileTest, AFailedWriteLeavesTheTargetAndNoTemporary) {
  // The target is a non-empty directory: the rename must fail, after the data was written.
  const fs::path target = dir_ / "busy";
  fs::create_directories(target / "inside");
  try {
    write_file_atomically(target.string(), std::vector<uint8_t>{1, 2, 3});
    FAIL() << "wrote over a directory";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot rename"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(target.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_directory(target / "inside"));
  EXPECT_EQ(entries(), 1u);
}

TEST_F(AtomicFileTest, NamesThePathWhenTheDirectoryIsMissing) {
  const std::string path = (dir_ / "no" / "such" / "map.bin").string();
  try {
    write_file_atomically(path, std::vector<uint8_t>{1});
    FAIL() << "wrote into a missing directory";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  try {
    read_file(path);
    FAIL() << "read a missing file";
  } catch (const std::system_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scooter::rt
