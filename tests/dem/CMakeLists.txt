# tests for dem/: physics asserted against closed forms and converged ODE solutions.
add_executable(test_dem
  test_collision.cpp
  test_contact_law.cpp
  test_energy.cpp
  test_barostat.cpp
  test_kinematics.cpp
  test_oscillation.cpp
  test_polydisperse.cpp
  test_preparation.cpp
  test_thread_pool.cpp)
target_link_libraries(test_dem PRIVATE enduring::dem GTest::gtest_main enduring_warnings)
enduring_add_test(dem test_dem LABELS quick)

# The paper's dense case at benchmark size (minutes): ctest -L dem_slow.
add_executable(test_dem_slow test_slow.cpp)
target_link_libraries(test_dem_slow PRIVATE enduring::dem GTest::gtest_main enduring_warnings)
enduring_add_test(dem_slow test_dem_slow LABELS dem_slow)
