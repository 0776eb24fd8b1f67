add_library(phrenic_io
  json_text.cpp
  input_limits.cpp
  label_image.cpp
  label_surface.cpp
  label_surface_vdb.cpp
  label_contours.cpp
  slice_stack.cpp
  pml.cpp
  lml.cpp
  vtk.cpp
  xml_util.cpp
  atomic_write.cpp
  # read_surface/write_surface: the dispatcher, then one file per format (io/formats.hpp)
  surface_io.cpp
  format_common.cpp
  format_obj.cpp
  format_ply.cpp
  format_off.cpp
  format_stl.cpp
  format_vtk_legacy.cpp
  format_pml_surface.cpp
  trace.cpp
  assimp_reader.cpp
  # CGAL is header-heavy: it lives in these two translation units only, behind io/validate.hpp.
  validate_cgal.cpp
  repair_cgal.cpp
)
# OpenCV (imgproc: contours; imgcodecs: slice stacks) privately, like nifticlib and CGAL; OpenVDB
# (Debian's libopenvdb-dev, found by hand: its FindOpenVDB.cmake wants Houdini-era variables) for
# the label surface, in label_surface_vdb.cpp only.
find_library(OPENVDB_LIBRARY openvdb REQUIRED)
find_package(TBB REQUIRED)
find_package(Imath REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
target_include_directories(phrenic_io PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(phrenic_io SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(phrenic_io PUBLIC phrenic_mesh Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE pugixml assimp::assimp CGAL::CGAL phrenic_nifti2 ${OpenCV_LIBS} ${OPENVDB_LIBRARY} TBB::tbb Imath::Imath)
# The checked build (docs/robustness.md): TBB's concurrent_hash_map, which OpenVDB's headers use
# here, downcasts its iterator's sentinel (address 0x3), which UBSan's alignment check reports.
# TBB's idiom, in its header; the check is off for this one file.
if(PHRENIC_SANITIZE OR PHRENIC_FUZZ)
  set_source_files_properties(label_surface_vdb.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=alignment)
endif()
