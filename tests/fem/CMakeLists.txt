# deal.II + PETSc + p4est on 2 MPI ranks: the toolchain check of the foundation issue.
add_executable(test_laplace_mpi test_laplace_mpi.cpp)
target_link_libraries(test_laplace_mpi PRIVATE enduring_dealii enduring_warnings)
enduring_add_test(laplace_mpi_2 test_laplace_mpi MPI 2 LABELS quick mpi)
