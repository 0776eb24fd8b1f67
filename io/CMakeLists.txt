add_library(phrenic_io
  label_image.cpp
  label_surface_cgal.cpp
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
target_include_directories(phrenic_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(phrenic_io PUBLIC phrenic_mesh Eigen3::Eigen PRIVATE pugixml assimp::assimp CGAL::CGAL phrenic_nifti2)
