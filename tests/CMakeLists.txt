# Unit and regression tests (GoogleTest), registered with ctest. Label `quick` marks the
# subset that runs in under two minutes (ctest -L quick).
add_subdirectory(common)
