# The fuzz harnesses (docs/robustness.md). Each fuzz_NAME.cpp defines LLVMFuzzerTestOneInput.
# - Always: replay_NAME, the harness over its seed corpus (tests/data, samples, fuzz/corpus) and
#   the inputs a fuzzer once failed on (fuzz/regressions/NAME), as the test Fuzz.NAME.
# - With PHRENIC_FUZZ (clang): fuzz_NAME, a libFuzzer program; tools/fuzz.sh runs them.
add_library(phrenic_fuzz_common STATIC fuzz_common.cpp)
target_include_directories(phrenic_fuzz_common PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(phrenic_fuzz_common PUBLIC
  PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples"
  PHRENIC_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
  PHRENIC_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus")

# phrenic_fuzz_target(NAME SOURCE EXTENSIONS [DEFINE])
function(phrenic_fuzz_target name source extensions)
  set(define ${ARGN})
  set(seeds ${PROJECT_SOURCE_DIR}/tests/data ${PROJECT_SOURCE_DIR}/samples
            ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  add_executable(replay_${name} ${source} replay_main.cpp)
  target_link_libraries(replay_${name} PRIVATE phrenic_fuzz_common phrenic_pipeline)
  target_compile_definitions(replay_${name} PRIVATE ${define})
  add_test(NAME Fuzz.${name} COMMAND replay_${name} --ext ${extensions} ${seeds})
  if(PHRENIC_FUZZ)
    add_executable(fuzz_${name} ${source})
    target_link_libraries(fuzz_${name} PRIVATE phrenic_fuzz_common phrenic_pipeline)
    target_compile_definitions(fuzz_${name} PRIVATE ${define})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  endif()
  # What tools/fuzz.sh needs to seed the target: its extensions and its seed folders.
  file(APPEND ${PROJECT_BINARY_DIR}/fuzz-targets.txt "${name} ${extensions} ${seeds}\n")
endfunction()

file(WRITE ${PROJECT_BINARY_DIR}/fuzz-targets.txt "")
phrenic_fuzz_target(pml fuzz_pml.cpp .pml)
phrenic_fuzz_target(lml fuzz_lml.cpp .lml)
phrenic_fuzz_target(scene fuzz_scene.cpp .yaml)
phrenic_fuzz_target(case fuzz_case.cpp .yaml)
phrenic_fuzz_target(points fuzz_points.cpp .csv,.xyz,.txt,.pts)
phrenic_fuzz_target(trace fuzz_trace.cpp .csv)
phrenic_fuzz_target(nifti fuzz_nifti.cpp .nii)
phrenic_fuzz_target(slice_stack fuzz_slice_stack.cpp .json)
foreach(format stl obj ply off vtk vtp gltf)
  phrenic_fuzz_target(surface_${format} fuzz_surface.cpp .${format} FUZZ_EXTENSION=".${format}")
endforeach()
