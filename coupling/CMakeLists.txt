# enduring::coupling: the age-spectrum law (law.hpp/.cpp: plain C++17 + Eigen, no deal.II),
# its law.prm reader (law_prm.cpp, the only file that sees deal.II through common/params.hpp),
# the material-point driver (point.cpp, point_main.cpp) and the calibration from DEM run files
# (fit.cpp: Eigen + common/hdf5.hpp; fit_main.cpp: `enduring fit`).
add_library(enduring_coupling law.cpp law_prm.cpp point.cpp point_main.cpp fit.cpp fit_main.cpp perturbed.cpp)
add_library(enduring::coupling ALIAS enduring_coupling)
target_link_libraries(enduring_coupling PUBLIC enduring::common PRIVATE enduring_warnings)
