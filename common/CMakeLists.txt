# enduring::common: the shared vocabulary (stress convention, schedules, age partition, units,
# HDF5, parameters). Only params.cpp includes deal.II.
configure_file(enduring_version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/enduring_version.hpp @ONLY)
add_custom_target(enduring_git_sha
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR}
          -DOUT=${CMAKE_CURRENT_BINARY_DIR}/generated/enduring_git_sha.hpp
          -P ${CMAKE_CURRENT_SOURCE_DIR}/git_sha.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/generated/enduring_git_sha.hpp
  COMMENT "Recording the git commit")
add_library(enduring_common
  hdf5.cpp
  stress.cpp
  schedule.cpp
  age_partition.cpp
  units.cpp
  params.cpp
  text.cpp
  version.cpp)
add_library(enduring::common ALIAS enduring_common)
target_include_directories(enduring_common PUBLIC ${PROJECT_SOURCE_DIR}
                                                  ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(enduring_common PUBLIC Eigen3::Eigen enduring_hdf5 enduring_dealii
                                      PRIVATE enduring_warnings)
add_dependencies(enduring_common enduring_git_sha)
