# The `enduring dem` front end: bad input handling, ensembles over MPI ranks.
add_test(NAME dem_run_bad_input COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/bad_input.sh $<TARGET_FILE:enduring>)
string(REPLACE ";" " " _mpiexec "${ENDURING_MPIEXEC}")
add_test(NAME dem_run_ensemble_2 COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/ensemble.sh $<TARGET_FILE:enduring>
                                         "${_mpiexec}")
set_tests_properties(dem_run_bad_input dem_run_ensemble_2 PROPERTIES LABELS "quick" TIMEOUT 300
                     ENVIRONMENT "${ENDURING_MPI_ENV}")
set_tests_properties(dem_run_ensemble_2 PROPERTIES LABELS "quick;mpi")
add_test(NAME dem_run_restart COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/restart.sh $<TARGET_FILE:enduring>)
set_tests_properties(dem_run_restart PROPERTIES LABELS "quick" TIMEOUT 300)
add_test(NAME dem_run_branch COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/branch.sh $<TARGET_FILE:enduring>)
set_tests_properties(dem_run_branch PROPERTIES LABELS "quick" TIMEOUT 300)
add_test(NAME dem_run_spectrum_snapshot COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/spectrum_snapshot.sh
                                                $<TARGET_FILE:enduring>)
set_tests_properties(dem_run_spectrum_snapshot PROPERTIES LABELS "quick" TIMEOUT 300)

# The run file's rate series against the events a ContactObserver counts (in-process).
add_executable(test_dem_run test_run_file.cpp)
target_link_libraries(test_dem_run PRIVATE enduring::dem_run GTest::gtest_main enduring_warnings)
enduring_add_test(dem_run_files test_dem_run LABELS quick TIMEOUT 300)
# The default time step, the --print-parameters round trip, the VTU contact ages.
foreach(_t default_dt print_parameters vtu_ages)
  add_test(NAME dem_run_${_t} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/${_t}.sh $<TARGET_FILE:enduring>)
  set_tests_properties(dem_run_${_t} PROPERTIES LABELS "quick" TIMEOUT 300)
endforeach()
# Size distributions (Particles/Radius distribution): the time step rule and the key checks
# (GoogleTest), and the front end end to end (bad input, a polydisperse run, branches).
add_executable(test_dem_run_polydisperse test_polydisperse_parameters.cpp)
target_link_libraries(test_dem_run_polydisperse PRIVATE enduring::dem_run GTest::gtest_main
                                                        enduring_warnings)
enduring_add_test(dem_run_polydisperse_parameters test_dem_run_polydisperse LABELS quick)
add_test(NAME dem_run_polydisperse COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/polydisperse.sh
                                           $<TARGET_FILE:enduring>)
set_tests_properties(dem_run_polydisperse PROPERTIES LABELS "quick" TIMEOUT 300
                     ENVIRONMENT "${ENDURING_MPI_ENV}")
