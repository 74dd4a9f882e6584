# validation/: the validation cases, the report generator and the `enduring` program, which
# ties every module together (the only place allowed to know them all).
add_library(enduring_validation case.cpp cases/registry.cpp)
target_link_libraries(enduring_validation PUBLIC enduring::common PRIVATE enduring_warnings)

add_executable(enduring cli/main.cpp cli/validate.cpp)
target_link_libraries(enduring PRIVATE enduring_validation enduring_warnings)
set_target_properties(enduring PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_compile_definitions(enduring PRIVATE ENDURING_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                            ENDURING_BINARY_DIR="${PROJECT_BINARY_DIR}")
