# validation/: the validation cases, the report generator and the `enduring` program, which
# ties every module together (the only place allowed to know them all).
add_library(enduring_validation case.cpp cases/registry.cpp cases/support.cpp
            cases/01_binary_collision/driver.cpp cases/07_shear_stop/driver.cpp
            cases/02_age_spectra/driver.cpp cases/03_direction_maps/driver.cpp
            cases/04_life_spans/driver.cpp cases/05_formation_breakage/driver.cpp
            cases/06_relaxation_time/driver.cpp cases/12_lammps_crosscheck/driver.cpp
            cases/preshear.cpp cases/08_oscillatory_shear/driver.cpp
            cases/10_slow_relaxation/driver.cpp cases/branches.cpp cases/calibration.cpp
            cases/09_law_vs_dem/driver.cpp cases/11_couette_cell/driver.cpp)
target_link_libraries(enduring_validation PUBLIC enduring::common enduring::dem enduring::dem_run
                                          enduring::coupling
                                          PRIVATE enduring_warnings)
string(REPLACE ";" " " _mpiexec "${ENDURING_MPIEXEC}")
target_compile_definitions(enduring_validation PRIVATE ENDURING_MPIEXEC_CMD="${_mpiexec}")

add_executable(enduring cli/main.cpp cli/validate.cpp ${PROJECT_SOURCE_DIR}/bench/dem_bench.cpp)
target_link_libraries(enduring PRIVATE enduring_validation enduring::dem_run enduring::dem_stats
                                       enduring::coupling enduring::fem enduring_warnings)
set_target_properties(enduring PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(enduring PRIVATE ENDURING_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                            ENDURING_BINARY_DIR="${PROJECT_BINARY_DIR}")
