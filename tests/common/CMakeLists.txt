add_executable(test_common test_schedule.cpp test_hdf5.cpp test_units.cpp test_params.cpp)
target_link_libraries(test_common PRIVATE enduring::common GTest::gtest_main enduring_warnings)
enduring_add_test(common test_common LABELS quick)
