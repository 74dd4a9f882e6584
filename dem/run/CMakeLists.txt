# The `enduring dem` front end: parameter file, preparation, run file, snapshots. Separate from
# the engine (dem/*.cpp), which knows nothing of files or deal.II.
add_library(enduring_dem_run run_parameters.cpp run_file.cpp checkpoint.cpp state.cpp ensemble.cpp vtu.cpp dem_main.cpp)
add_library(enduring::dem_run ALIAS enduring_dem_run)
target_link_libraries(enduring_dem_run PUBLIC enduring::dem enduring::dem_stats enduring::common MPI::MPI_CXX PRIVATE enduring_warnings)
