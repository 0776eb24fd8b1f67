cmake_minimum_required(VERSION 3.20)
project(phrenic VERSION 0.1 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)

option(PHRENIC_BUILD_TESTS "Build the test suite" ON)
option(PHRENIC_BUILD_BENCH "Build the benchmark programs" ON)
# A checked build (docs/robustness.md): AddressSanitizer and UndefinedBehaviorSanitizer, and any
# report ends the program with a failure. PHRENIC_FUZZ adds the libFuzzer targets of fuzz/ (clang).
option(PHRENIC_SANITIZE "Build with ASan and UBSan; any report fails" OFF)
option(PHRENIC_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
if(PHRENIC_SANITIZE OR PHRENIC_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(PHRENIC_SANITIZE)
endif()
# The numerical libraries (mesh, sim, registration) are read by no reader, so they leave out
# UBSan's per-access pointer checks. Those checks kept clang from inlining Eigen's small
# expressions (112 functions out of line in sim/step.cpp), which made whole simulations 26 times
# slower than Release; ASan still checks every access there. docs/robustness.md has the figures.
function(phrenic_numeric_library target)
  if(PHRENIC_SANITIZE OR PHRENIC_FUZZ)
    target_compile_options(${target} PRIVATE -fno-sanitize=object-size,null,alignment,pointer-overflow)
  endif()
endfunction()
if(PHRENIC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PHRENIC_FUZZ needs clang (CXX=clang++): libFuzzer is clang's")
  endif()
  # libFuzzer's coverage without its comparison tracing (trace-cmp, in -fsanitize=fuzzer-no-link),
  # which slowed the test suite in this tree 25-50 times over: the same build runs both.
  add_compile_options(-fsanitize-coverage=inline-8bit-counters,pc-table)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(pugixml REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(assimp REQUIRED)
find_package(CGAL REQUIRED)
find_package(Ceres REQUIRED)
find_package(OpenSSL REQUIRED)
# Debian's libnifti2-dev: its NIFTIConfig.cmake names /usr/lib/libznz.so.3.0.0, which the package
# installs under the multiarch folder instead, so the library is found by hand.
find_path(NIFTI_INCLUDE_DIR nifti2_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI2_LIBRARY nifti2 REQUIRED)
find_library(NIFTI_ZNZ_LIBRARY znz REQUIRED)
add_library(phrenic_nifti2 INTERFACE)
target_include_directories(phrenic_nifti2 SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(phrenic_nifti2 INTERFACE ${NIFTI2_LIBRARY} ${NIFTI_ZNZ_LIBRARY})

# One library per top-level folder: mesh (triangle-list topology, shared by the next three), io
# (files), registration (distance queries, alignment and elastic matching), sim (the discrete
# model, knows no files), pipeline (stages, scene files, command line), report (the HTML page and
# its pictures).
add_subdirectory(mesh)
add_subdirectory(io)
add_subdirectory(registration)
add_subdirectory(report)
add_subdirectory(sim)
add_subdirectory(pipeline)

if(PHRENIC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PHRENIC_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# The fuzz harnesses: always built as replay programs that run their corpus as tests; with
# PHRENIC_FUZZ, also as libFuzzer programs (tools/fuzz.sh).
add_subdirectory(fuzz)
