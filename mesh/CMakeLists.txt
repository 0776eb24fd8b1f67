# The combinatorial facts of triangle lists (mesh/topology.hpp): the one core io, sim and
# registration share. Eigen only.
add_library(phrenic_mesh
  topology.cpp
  facing.cpp
)
target_include_directories(phrenic_mesh PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(phrenic_mesh PUBLIC Eigen3::Eigen)
phrenic_numeric_library(phrenic_mesh)
