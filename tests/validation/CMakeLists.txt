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
