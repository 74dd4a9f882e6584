# enduring::fem: the deal.II Couette cell (issue #6). maxwell.cpp and age_spectrum_material.cpp
# are plain C++/Eigen; couette_cell.cpp (the solver) and couette_main.cpp (the program) are
# the deal.II translation units.
add_library(enduring_fem maxwell.cpp age_spectrum_material.cpp law_units.cpp viscous_material.cpp
                         couette_cell.cpp couette_main.cpp)
add_library(enduring::fem ALIAS enduring_fem)
target_link_libraries(enduring_fem PUBLIC enduring::coupling enduring::common MPI::MPI_CXX
                                   PRIVATE enduring_warnings)
