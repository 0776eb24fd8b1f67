add_library(phrenic_io
  pml.cpp
  lml.cpp
  vtk.cpp
  xml_util.cpp
)
target_include_directories(phrenic_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(phrenic_io PUBLIC Eigen3::Eigen PRIVATE pugixml)
