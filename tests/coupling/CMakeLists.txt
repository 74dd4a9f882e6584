# tests for coupling/: the age-spectrum law, law.prm and the material-point driver.
add_executable(test_coupling test_law.cpp test_law_prm.cpp)
target_link_libraries(test_coupling PRIVATE enduring::coupling GTest::gtest_main enduring_warnings)
enduring_add_test(coupling test_coupling LABELS quick)
