add_executable(bench_simulate bench_simulate.cpp)
target_link_libraries(bench_simulate PRIVATE phrenic_pipeline)
target_compile_definitions(bench_simulate PRIVATE PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples")

add_executable(bench_mesh bench_mesh.cpp)
target_link_libraries(bench_mesh PRIVATE phrenic_io)

add_executable(bench_distance bench_distance.cpp)
target_link_libraries(bench_distance PRIVATE phrenic_registration phrenic_io)

add_executable(bench_register bench_register.cpp)
target_link_libraries(bench_register PRIVATE phrenic_pipeline)

add_executable(bench_convergence bench_convergence.cpp)
target_link_libraries(bench_convergence PRIVATE phrenic_pipeline)
target_compile_definitions(bench_convergence PRIVATE PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples")

add_executable(bench_fit bench_fit.cpp)
target_link_libraries(bench_fit PRIVATE phrenic_pipeline)
target_compile_definitions(bench_fit PRIVATE PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples")

add_executable(bench_labels bench_labels.cpp)
target_link_libraries(bench_labels PRIVATE phrenic_io)
target_compile_definitions(bench_labels PRIVATE PHRENIC_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data")

# The registration's ground-truth suite over real shapes (issue 16); its --quick form is a test.
add_executable(bench_register_truth bench_register_truth.cpp)
target_link_libraries(bench_register_truth PRIVATE phrenic_pipeline)
target_compile_definitions(bench_register_truth PRIVATE PHRENIC_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
                                                         PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples")
if(PHRENIC_BUILD_TESTS)
  add_test(NAME RegisterTruth.QuickSuite COMMAND bench_register_truth --quick)
endif()

# Every bench program handles its own arguments: --help exits 0, an unknown one exits 2 with an
# error line (never an uncaught exception).
if(PHRENIC_BUILD_TESTS)
  foreach(program bench_simulate bench_mesh bench_distance bench_register bench_convergence bench_fit bench_labels bench_register_truth)
    add_test(NAME BenchArguments.${program}Help COMMAND ${program} --help)
    set_tests_properties(BenchArguments.${program}Help PROPERTIES PASS_REGULAR_EXPRESSION "usage: ${program}")
    add_test(NAME BenchArguments.${program}Unknown COMMAND ${program} --no-such-option)
    set_tests_properties(BenchArguments.${program}Unknown PROPERTIES PASS_REGULAR_EXPRESSION "error: ")
  endforeach()
endif()
