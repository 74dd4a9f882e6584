# Unit and regression tests (GoogleTest), registered with ctest. Label `quick` marks the
# subset that runs in under two minutes (ctest -L quick).
add_subdirectory(common)
add_subdirectory(dem)
add_subdirectory(coupling)
add_subdirectory(fem)
add_subdirectory(dem_run)

if(ENDURING_CLANG_FORMAT)
  add_test(NAME format COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_format.sh ${PROJECT_SOURCE_DIR}
                               ${ENDURING_CLANG_FORMAT})
  set_tests_properties(format PROPERTIES LABELS quick)
else()
  message(FATAL_ERROR "clang-format not found: apt-get install clang-format")
endif()
add_subdirectory(stats)
add_subdirectory(validation)

# The validation runner end to end on its fastest case (criteria, report, results.json).
add_test(NAME validation_smoke COMMAND enduring validate --cases 01_binary_collision
                                 --output ${CMAKE_BINARY_DIR}/Testing/validation_smoke)
set_tests_properties(validation_smoke PROPERTIES LABELS quick TIMEOUT 300)
