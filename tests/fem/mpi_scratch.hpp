// Shared by the Couette tests that run on several ranks: rank 0 does the file work, and a
// fresh scratch directory per test that is removed when the test passes.
#pragma once

#include <deal.II/base/mpi.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <string>
#include <system_error>
#include <unistd.h>

namespace enduring::fem::test {

inline bool root() {
  return dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
}

/// A fresh directory under the system's temporary directory named after `prefix` and rank 0's
/// process id (so ctest may run the 1- and 2-rank tests together). Collective: every rank
/// constructs and destroys it at the same point of the test. On destruction, once every rank
/// has finished with the files, rank 0 removes the directory if the test has not failed on
/// any rank, and otherwise keeps it and prints its path.
class ScratchDir {
public:
  explicit ScratchDir(const std::string& prefix) {
    MPI_Barrier(MPI_COMM_WORLD);
    const auto id = dealii::Utilities::MPI::broadcast(MPI_COMM_WORLD, static_cast<long>(getpid()));
    path_ = std::filesystem::temp_directory_path() / (prefix + std::to_string(id));
    if (root()) {
      std::filesystem::remove_all(path_);
      std::filesystem::create_directories(path_);
    }
    MPI_Barrier(MPI_COMM_WORLD);
  }
  ~ScratchDir() {
    int failed = ::testing::Test::HasFailure() ? 1 : 0;
    MPI_Allreduce(MPI_IN_PLACE, &failed, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    if (!root())
      return;
    if (failed) {
      std::cerr << "test failed: scratch directory kept: " << path_.string() << std::endl;
    } else {
      std::error_code ec;
      std::filesystem::remove_all(path_, ec);
    }
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  operator const std::filesystem::path&() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

private:
  std::filesystem::path path_;
};

} // namespace enduring::fem::test
