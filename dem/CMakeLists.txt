# enduring::dem: the DEM engine core (plain C++17 + Eigen + std::thread; no deal.II header).
add_library(enduring_dem
  config.cpp
  contact_table.cpp
  neighbour.cpp
  pair_kernel.cpp
  prepare.cpp
  simulation.cpp
  system.cpp
  thread_pool.cpp)
add_library(enduring::dem ALIAS enduring_dem)
target_link_libraries(enduring_dem PUBLIC enduring::common Threads::Threads
                                   PRIVATE enduring_warnings)
add_subdirectory(stats)
