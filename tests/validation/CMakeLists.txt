# The validation suite's smoke version (issue #7): tiny steady-shear runs of `enduring dem`
# judged by analyses of cases 02, 03 and 05 with criteria fixed in smoke_criteria.txt. Correct
# physics passes; each negative control (flipped dashpot sign, streaming term dropped from the
# contact relative velocity) must fail at least one criterion.
add_executable(test_validation_smoke test_smoke.cpp)
target_link_libraries(test_validation_smoke PRIVATE enduring_validation GTest::gtest
                                                    enduring_warnings)
add_test(NAME validation_negative_controls
         COMMAND test_validation_smoke $<TARGET_FILE:enduring> ${CMAKE_CURRENT_SOURCE_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/smoke)
set_tests_properties(validation_negative_controls PROPERTIES LABELS quick TIMEOUT 300)

# The analyses of the branched cases (07, 08, 10) on histories with known answers: no DEM runs.
add_executable(test_validation_branches test_branches.cpp)
target_link_libraries(test_validation_branches PRIVATE enduring_validation GTest::gtest_main
                                                       enduring_warnings)
add_test(NAME validation_branch_analysis COMMAND test_validation_branches)
set_tests_properties(validation_branch_analysis PROPERTIES LABELS quick TIMEOUT 60)
