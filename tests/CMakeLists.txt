find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(phrenic_tests
  test_pml.cpp
  test_lml.cpp
  test_trace.cpp
  test_vtk.cpp
  test_volume.cpp
  test_forces.cpp
  test_physical.cpp
  test_refine.cpp
  test_scene.cpp
  test_samples.cpp
  test_surface_io.cpp
  test_validate.cpp
  test_compare.cpp
  test_distance.cpp
  test_rigid.cpp
  test_nonrigid.cpp
  test_slices.cpp
  test_register.cpp
  test_landmarks.cpp
  test_sanity.cpp
  test_fit.cpp
  test_predict.cpp
  test_measures.cpp
  test_run.cpp
  test_scene_writer.cpp
  test_register_scene.cpp
  test_label_image.cpp
  test_mesh_topology.cpp
  test_robustness.cpp
  test_commands.cpp
)
target_link_libraries(phrenic_tests PRIVATE phrenic_pipeline GTest::gtest_main yaml-cpp phrenic_nifti2)
target_compile_definitions(phrenic_tests PRIVATE
  PHRENIC_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data"
  PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples"
  PHRENIC_EXE="$<TARGET_FILE:phrenic>"
  PHRENIC_MAKE_TWIN="$<TARGET_FILE:make_twin_case>")
add_dependencies(phrenic_tests phrenic make_twin_case)
gtest_discover_tests(phrenic_tests DISCOVERY_TIMEOUT 60)

# The twin case's surfaces (samples/twin/): regenerated and compared byte for byte by RunCase tests.
add_executable(make_twin_case make_twin_case.cpp)
target_link_libraries(make_twin_case PRIVATE phrenic_pipeline)
target_compile_definitions(make_twin_case PRIVATE PHRENIC_SAMPLES="${PROJECT_SOURCE_DIR}/samples")

# The report's pictures: their own executable, so that OpenCV (which decodes the PNGs here) links
# only where it is used.
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_executable(test_render test_render.cpp)
target_include_directories(test_render SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(test_render PRIVATE phrenic_report GTest::gtest_main ${OpenCV_LIBS})
gtest_discover_tests(test_render DISCOVERY_TIMEOUT 60)

# Label images beyond NIfTI: contours, faces, slice stacks (written here with OpenCV).
add_executable(test_labels test_labels.cpp)
target_include_directories(test_labels SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(test_labels PRIVATE phrenic_pipeline GTest::gtest_main ${OpenCV_LIBS})
target_compile_definitions(test_labels PRIVATE PHRENIC_TEST_DATA="${PROJECT_SOURCE_DIR}/tests/data" PHRENIC_EXE="$<TARGET_FILE:phrenic>")
add_dependencies(test_labels phrenic)
gtest_discover_tests(test_labels DISCOVERY_TIMEOUT 60)
