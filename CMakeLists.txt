# enduring: contact-age statistics, the age-spectrum law and a deal.II Couette cell.
# One build over deal.II 9.4 (PETSc, p4est, MPI), Eigen 3.4, HDF5 (Open MPI variant),
# Open MPI, GoogleTest and Google Benchmark, all from Debian 12 packages.
cmake_minimum_required(VERSION 3.18)

# deal.II sets the compiler it was built with; read its configuration before project().
find_package(deal.II 9.4 QUIET HINTS ${DEAL_II_DIR} $ENV{DEAL_II_DIR} /usr/lib/x86_64-linux-gnu/cmake/deal.II
             /usr/share/cmake/deal.II)
if(NOT deal.II_FOUND)
  message(FATAL_ERROR "deal.II 9.4 not found: install the Debian package libdeal.ii-dev "
                      "(apt-get install libdeal.ii-dev), or run ./enduring which installs it.")
endif()

project(enduring VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# deal.II links some hundred shared libraries; gold links them in seconds where ld.bfd takes minutes.
add_link_options(-fuse-ld=gold -Wl,--as-needed)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type (Release, Debug, RelWithDebInfo)" FORCE)
endif()

option(ENDURING_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ENDURING_BUILD_BENCH "Build the benchmarks in bench/" ON)

# ---------------------------------------------------------------- dependencies
# Each missing dependency fails the configure with the Debian package that provides it.
foreach(_check DEAL_II_WITH_PETSC DEAL_II_WITH_P4EST DEAL_II_WITH_MPI)
  if(NOT ${_check})
    message(FATAL_ERROR "deal.II was built without ${_check}; enduring needs Debian's libdeal.ii-dev")
  endif()
endforeach()

find_package(Eigen3 3.4 QUIET NO_MODULE)
if(NOT TARGET Eigen3::Eigen)
  message(FATAL_ERROR "Eigen 3.4 not found: apt-get install libeigen3-dev")
endif()

find_package(MPI QUIET COMPONENTS C CXX)
if(NOT MPI_CXX_FOUND)
  message(FATAL_ERROR "MPI not found: apt-get install libopenmpi-dev openmpi-bin")
endif()

# The Open MPI variant of HDF5, the one deal.II links.
set(HDF5_PREFER_PARALLEL TRUE)
find_package(HDF5 QUIET COMPONENTS C)
if(NOT HDF5_FOUND OR NOT HDF5_IS_PARALLEL)
  message(FATAL_ERROR "HDF5 with MPI not found: apt-get install libhdf5-openmpi-dev")
endif()

find_package(GTest QUIET)
if(NOT GTest_FOUND)
  message(FATAL_ERROR "GoogleTest not found: apt-get install libgtest-dev googletest")
endif()
if(ENDURING_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(NOT benchmark_FOUND)
    message(FATAL_ERROR "Google Benchmark not found: apt-get install libbenchmark-dev "
                        "(or configure with -DENDURING_BUILD_BENCH=OFF)")
  endif()
endif()
find_package(Threads REQUIRED)

find_program(ENDURING_LAMMPS NAMES lmp lmp_serial lmp_mpi)
if(NOT ENDURING_LAMMPS)
  message(FATAL_ERROR "LAMMPS (the benchmark and cross-check peer) not found: apt-get install lammps")
endif()
find_program(ENDURING_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT ENDURING_PYTHON)
  message(FATAL_ERROR "Debian's /usr/bin/python3 not found: apt-get install python3-matplotlib "
                      "python3-h5py python3-numpy")
endif()
execute_process(COMMAND ${ENDURING_PYTHON} -c "import matplotlib, h5py, numpy"
                RESULT_VARIABLE _py_ok OUTPUT_QUIET ERROR_QUIET)
if(NOT _py_ok EQUAL 0)
  message(FATAL_ERROR "${ENDURING_PYTHON} cannot import matplotlib, h5py and numpy: "
                      "apt-get install python3-matplotlib python3-h5py python3-numpy")
endif()
find_program(ENDURING_CLANG_FORMAT NAMES clang-format clang-format-14)

if(NOT TARGET ${DEAL_II_TARGET_RELEASE})
  include(${DEAL_II_TARGET_CONFIG})
endif()
# deal.II as one imported target, its headers as system headers (no warnings from them).
add_library(enduring_dealii INTERFACE)
target_include_directories(enduring_dealii SYSTEM INTERFACE ${DEAL_II_INCLUDE_DIRS})
target_compile_definitions(enduring_dealii INTERFACE ${DEAL_II_USER_DEFINITIONS})
if(CMAKE_BUILD_TYPE STREQUAL "Debug")
  target_link_libraries(enduring_dealii INTERFACE ${DEAL_II_TARGET_DEBUG})
  target_compile_definitions(enduring_dealii INTERFACE DEBUG)
else()
  target_link_libraries(enduring_dealii INTERFACE ${DEAL_II_TARGET_RELEASE})
endif()

add_library(enduring_hdf5 INTERFACE)
target_include_directories(enduring_hdf5 SYSTEM INTERFACE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_link_libraries(enduring_hdf5 INTERFACE ${HDF5_C_LIBRARIES} MPI::MPI_C)
target_compile_definitions(enduring_hdf5 INTERFACE ${HDF5_C_DEFINITIONS})

# ---------------------------------------------------------------- project code settings
# Warnings are errors in the project's own code only.
add_library(enduring_warnings INTERFACE)
target_compile_options(enduring_warnings INTERFACE -Wall -Wextra -Wpedantic -Werror)
if(ENDURING_SANITIZE)
  target_compile_options(enduring_warnings INTERFACE -fsanitize=address,undefined
                                                     -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(enduring_warnings INTERFACE -fsanitize=address,undefined)
endif()

# Open MPI refuses to run as root and to oversubscribe by default: both are allowed here, in
# one place, for every MPI test (CI runs as root on 2 cores).
set(ENDURING_MPIEXEC ${MPIEXEC_EXECUTABLE} --allow-run-as-root --oversubscribe)
# Ranks yield when idle so that oversubscribed or busy cores do not spin.
set(ENDURING_MPI_ENV "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1;OMPI_MCA_btl_vader_single_copy_mechanism=none;OMPI_MCA_mpi_yield_when_idle=1")

# enduring_add_test(NAME target [MPI n] [LABELS a b] [ARGS ...])
function(enduring_add_test name target)
  cmake_parse_arguments(T "" "MPI;TIMEOUT" "LABELS;ARGS" ${ARGN})
  if(T_MPI)
    add_test(NAME ${name} COMMAND ${ENDURING_MPIEXEC} -n ${T_MPI} $<TARGET_FILE:${target}> ${T_ARGS})
  else()
    add_test(NAME ${name} COMMAND ${target} ${T_ARGS})
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT}
                                          ENVIRONMENT "${ENDURING_MPI_ENV}")
endfunction()


enable_testing()

add_subdirectory(common)
add_subdirectory(dem)
add_subdirectory(dem/run)
add_subdirectory(coupling)
add_subdirectory(fem)
add_subdirectory(validation)
add_subdirectory(tests)
if(ENDURING_BUILD_BENCH)
  add_subdirectory(bench)
endif()
