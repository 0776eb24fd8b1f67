add_library(phrenic_sim
  geometry.cpp
  refine.cpp
  coefficients.cpp
  membrane.cpp
  volume.cpp
  shape_memory.cpp
  activation.cpp
  compile.cpp
  compile_materials.cpp
  step.cpp
  implicit.cpp
  stability.cpp
  monitors.cpp
  sanity.cpp
)
target_include_directories(phrenic_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(phrenic_sim PUBLIC phrenic_mesh Eigen3::Eigen)
phrenic_numeric_library(phrenic_sim)
