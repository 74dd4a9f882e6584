# deal.II + PETSc + p4est on 2 MPI ranks: the toolchain check of the foundation issue.
add_executable(test_laplace_mpi test_laplace_mpi.cpp)
target_link_libraries(test_laplace_mpi PRIVATE enduring_dealii enduring_warnings)
enduring_add_test(laplace_mpi_2 test_laplace_mpi MPI 2 LABELS quick mpi)

# The quadrature-point material interface and the built-in Jaumann-Maxwell material.
add_executable(test_fem_material test_fem_material.cpp)
target_link_libraries(test_fem_material PRIVATE enduring::fem GTest::gtest_main enduring_warnings)
enduring_add_test(fem_material test_fem_material LABELS quick)

# The Couette cell against closed forms, with the coupling/ law, and the program; prescribed
# kinematics against the material-point driver; checkpoint/restart; the unit conversion of the
# law and the dashpot regularization (test_couette_units.cpp); the shear-band width's
# convergence under radial subdivision (test_couette_band.cpp). Every test on one rank; on
# two ranks the rank test (MPI_COMM_WORLD against one rank), the restarts and the short cases
# (the long time series stay serial: tiny latency-bound solves are slow on oversubscribed
# cores, where Open MPI should yield instead of spinning; the SI-law program test's three runs
# took 132 s on 2 loaded ranks and stay serial).
add_executable(test_couette test_couette.cpp test_couette_program.cpp test_couette_checkpoint.cpp
                            test_couette_units.cpp test_couette_band.cpp)
target_link_libraries(test_couette PRIVATE enduring::fem GTest::gtest enduring_warnings)
enduring_add_test(fem_couette test_couette LABELS quick)
enduring_add_test(fem_couette_mpi_2 test_couette MPI 2 LABELS quick mpi
                  ARGS --gtest_filter=*Ranks*:CouetteBand.WidthConverges*:*HConvergence*:*Rigid*:*TorqueDriven*:*LinearTorque*:CouetteProgram*:CouetteRestart*-*SILaw*)
