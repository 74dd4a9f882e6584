# tests for dem/stats/: the contact-age statistics checked on synthetic contact streams with known
# life-span laws, and on a small sheared box of the DEM engine.
add_executable(test_stats test_synthetic.cpp test_io.cpp test_engine.cpp test_rates.cpp)
target_link_libraries(test_stats PRIVATE enduring::dem_stats GTest::gtest_main enduring_warnings)
enduring_add_test(stats test_stats LABELS quick)
