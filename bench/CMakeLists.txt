# Benchmarks (Google Benchmark and the side-by-side runs against LAMMPS). Not timed tests:
# their figures go to docs/performance.md with the command that produced them.
