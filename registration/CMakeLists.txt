add_library(phrenic_registration
  distance.cpp
  sampling.cpp
  transform.cpp
  rigid.cpp
  nonrigid.cpp
  slices.cpp
  carry.cpp
  landmarks.cpp
  # CGAL's AABB tree (the benchmark's baseline) lives in this one translation unit.
  cgal_distance.cpp
)
target_include_directories(phrenic_registration PUBLIC ${PROJECT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(phrenic_registration PUBLIC phrenic_mesh phrenic_io Eigen3::Eigen PRIVATE CGAL::CGAL Threads::Threads)
phrenic_numeric_library(phrenic_registration)
