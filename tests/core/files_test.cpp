// Tests of the file helpers: atomic write-then-rename leaves either the old file or the new one,
// never a temporary; digests against published SHA-256 test vectors.
#include "pipeline/core/files.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <ostream>
#include <stdexcept>

#include "pipeline/core/errors.h"
#include "tests/test_support.h"

namespace s2m {
namespace {

namespace fs = std::filesystem;

// Names of the files left in a folder that carry the temporary marker.
int temporaries_in(const std::string& dir) {
  int n = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.path().filename().string().find(kTempMarker) != std::string::npos) ++n;
  }
  return n;
}

TEST(AtomicWrite, WritesContentAndLeavesNoTemporary) {
  const std::string dir = test::scratch_dir("files_atomic_ok");
  const std::string path = dir + "/sub/folder/out.txt";  // parent folders are created
  atomic_write(path, [](std::ostream& out) { out << "hello\n" << 42; });
  EXPECT_EQ(read_text_file(path), "hello\n42");
  EXPECT_EQ(temporaries_in(dir), 0);
  atomic_write_text(path, "replaced");
  EXPECT_EQ(read_text_file(path), "replaced");
  EXPECT_EQ(temporaries_in(dir), 0);
}

TEST(AtomicWrite, LinkOrCopyPutsTheSameBytesInPlaceAndOutlivesTheSource) {
  const std::string dir = test::scratch_dir("files_atomic_link");
  const std::string from = dir + "/a/cloud.ply";
  const std::string to = dir + "/b/cloud.ply";  // parent folders are created
  atomic_write_text(from, "first");
  atomic_write_text(to, "old");
  atomic_link_or_copy(from, to);
  EXPECT_EQ(read_text_file(to), "first");
  EXPECT_EQ(temporaries_in(dir), 0);
  // The source replaced (a rename, as every writer here does) or removed leaves the copy alone.
  atomic_write_text(from, "second");
  EXPECT_EQ(read_text_file(to), "first");
  std::filesystem::remove(from);
  EXPECT_EQ(read_text_file(to), "first");
  EXPECT_THROW(atomic_link_or_copy(dir + "/missing.ply", to), IoError);
  EXPECT_EQ(read_text_file(to), "first");
  EXPECT_EQ(temporaries_in(dir), 0);
}

TEST(AtomicWrite, ThrowingWriterLeavesTargetUntouched) {
  const std::string dir = test::scratch_dir("files_atomic_throw");
  const std::string path = dir + "/out.txt";
  atomic_write_text(path, "original");
  EXPECT_THROW(atomic_write(path,
                            [](std::ostream& out) {
                              out << "half a file";
                              throw std::runtime_error("writer failed");
                            }),
               std::runtime_error);
  EXPECT_EQ(read_text_file(path), "original");
  EXPECT_EQ(temporaries_in(dir), 0);
  // A target that did not exist stays absent.
  EXPECT_THROW(atomic_write(dir + "/new.txt", [](std::ostream&) { throw IoError("x", "boom"); }), IoError);
  EXPECT_FALSE(file_exists(dir + "/new.txt"));
  EXPECT_EQ(temporaries_in(dir), 0);
}

TEST(Files, RemoveTemporariesCountsOnlyMarkedFiles) {
  const std::string dir = test::scratch_dir("files_temps");
  fs::create_directories(dir + "/a/b");
  std::ofstream(dir + "/keep.ply") << "x";
  // Writer PIDs above any pid_max (2^22): dead, whatever runs on the machine.
  std::ofstream(dir + "/x.ply" + kTempMarker + ".999999998") << "x";
  std::ofstream(dir + "/a/b/y.yaml" + kTempMarker + ".999999999") << "x";
  EXPECT_EQ(remove_temporaries(dir), 2);
  EXPECT_TRUE(file_exists(dir + "/keep.ply"));
  EXPECT_EQ(temporaries_in(dir), 0);
  EXPECT_EQ(remove_temporaries(dir + "/does-not-exist"), 0);
}

TEST(Files, Sha256KnownVectors) {
  EXPECT_EQ(sha256_text(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_text("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string dir = test::scratch_dir("files_sha");
  atomic_write_text(dir + "/abc.txt", "abc");
  EXPECT_EQ(sha256_file(dir + "/abc.txt"), sha256_text("abc"));
  EXPECT_THROW(sha256_file(dir + "/missing"), IoError);
}

TEST(Files, ReadTextFileErrors) {
  const std::string dir = test::scratch_dir("files_read");
  try {
    read_text_file(dir + "/missing.txt");
    ADD_FAILURE();
  } catch (const IoError& e) {
    EXPECT_EQ(e.file(), dir + "/missing.txt");
    EXPECT_EQ(e.reason(), "no such file");
  }
  EXPECT_FALSE(file_exists(dir));  // a folder is not a file
}

}  // namespace
}  // namespace s2m
