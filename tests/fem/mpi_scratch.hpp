// Shared by the Couette tests that run on several ranks: rank 0 does the file work, and a
// fresh scratch directory per test.
#pragma once

#include <deal.II/base/mpi.h>

#include <filesystem>
#include <string>
#include <unistd.h>

namespace enduring::fem::test {

inline bool root() {
  return dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
}

/// A fresh directory under the system's temporary directory named after `prefix` and rank 0's
/// process id (so ctest may run the 1- and 2-rank tests together). Every rank has finished
/// with the previous test's files before rank 0 removes them.
inline std::filesystem::path mpi_scratch(const std::string& prefix) {
  MPI_Barrier(MPI_COMM_WORLD);
  const auto id = dealii::Utilities::MPI::broadcast(MPI_COMM_WORLD, static_cast<long>(getpid()));
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / (prefix + std::to_string(id));
  if (root()) {
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
  }
  MPI_Barrier(MPI_COMM_WORLD);
  return d;
}

} // namespace enduring::fem::test
