# enduring::dem_stats: the contact-age statistics layer (issue 4) on top of the DEM engine's
# ContactObserver interface, and the `enduring spectra` front end. Plain C++17 + Eigen + HDF5.
add_library(enduring_dem_stats age_statistics.cpp jackknife.cpp rate_balance.cpp spectra_main.cpp)
add_library(enduring::dem_stats ALIAS enduring_dem_stats)
target_link_libraries(enduring_dem_stats PUBLIC enduring::dem enduring::common
                                         PRIVATE enduring_warnings)
