# tests for dem/stats/: the contact-age statistics checked on synthetic contact streams with known
# life-span laws, and on a small sheared box of the DEM engine.
add_executable(test_stats test_synthetic.cpp test_io.cpp test_engine.cpp test_rates.cpp)
target_link_libraries(test_stats PRIVATE enduring::dem_stats GTest::gtest_main enduring_warnings)
enduring_add_test(stats test_stats LABELS quick)

# Issue #4's checks on real runs: a 2-replica ensemble with more than 1e5 breaks (Eq. 11, the
# direction maps) and the linear-against-Hertz short-age negative control. Minutes: ctest -L slow.
add_executable(test_stats_real test_real_run.cpp)
target_link_libraries(test_stats_real PRIVATE enduring::dem_stats GTest::gtest enduring_warnings)
string(REPLACE ";" " " _mpiexec "${ENDURING_MPIEXEC}")
add_test(NAME stats_real_run COMMAND test_stats_real $<TARGET_FILE:enduring> "${_mpiexec}"
                                     ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(stats_real_run PROPERTIES LABELS "slow;mpi" TIMEOUT 1500
                                               ENVIRONMENT "${ENDURING_MPI_ENV}")
