# Benchmarks (Google Benchmark and the side-by-side runs against LAMMPS). Not timed tests:
# their figures go to docs/performance.md with the command that produced them.
# `enduring bench law`: one update of the age-spectrum law (issue #5).
add_executable(law_bench law_bench.cpp)
target_link_libraries(law_bench PRIVATE enduring::coupling benchmark::benchmark_main enduring_warnings)
# `enduring bench dem` is part of the enduring program (bench/dem_bench.cpp, linked there).
# `enduring bench fem`: the Couette cell with the age-spectrum law (issue #6); runs its parts as
# child processes, the 2-rank part under mpirun.
add_executable(fem_bench fem_bench.cpp)
target_link_libraries(fem_bench PRIVATE enduring::fem enduring_dealii enduring_warnings)
