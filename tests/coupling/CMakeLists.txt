# tests for coupling/: the age-spectrum law, law.prm and the material-point driver.
add_executable(test_coupling test_law.cpp test_law_prm.cpp)
target_link_libraries(test_coupling PRIVATE enduring::coupling GTest::gtest_main enduring_warnings)
enduring_add_test(coupling test_coupling LABELS quick)
# the calibration (`enduring fit`): exact steady state, NNLS, synthetic round trips, bad input.
add_executable(test_fit test_fit.cpp)
target_link_libraries(test_fit PRIVATE enduring::coupling GTest::gtest_main enduring_warnings)
target_compile_definitions(test_fit PRIVATE ENDURING_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")
enduring_add_test(fit test_fit LABELS quick)
# the oscillation datum of the calibration: closed-form modulus vs the integrated law, noise-free
# recovery of the stiffness scales, the negative control without it, bad oscillation run files.
add_executable(test_fit_oscillation test_oscillation.cpp)
target_link_libraries(test_fit_oscillation PRIVATE enduring::coupling GTest::gtest_main enduring_warnings)
enduring_add_test(fit_oscillation test_fit_oscillation LABELS quick)
# the perturbed-rest datum (Eqs. 24-28): c_p from breaks by age on exact synthetic populations
# (coverage, the age-independent negative control), c_l and c_f from a run file, refusals.
add_executable(test_fit_perturbed test_perturbed.cpp)
target_link_libraries(test_fit_perturbed PRIVATE enduring::coupling GTest::gtest_main enduring_warnings)
enduring_add_test(fit_perturbed test_fit_perturbed LABELS quick)
