add_library(phrenic_pipeline
  breathing.cpp
  case.cpp
  compare.cpp
  files.cpp
  fit.cpp
  fit_parameters.cpp
  fit_report.cpp
  mesh_stage.cpp
  predict.cpp
  pml_geometry.cpp
  register.cpp
  labels.cpp
  run.cpp
  run_report.cpp
  sanity.cpp
  scene.cpp
  yaml_reader.cpp
  scene_writer.cpp
  simulate.cpp
)
target_include_directories(phrenic_pipeline PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(phrenic_pipeline PUBLIC phrenic_io phrenic_registration phrenic_sim nlohmann_json::nlohmann_json
                      PRIVATE phrenic_report yaml-cpp Ceres::ceres OpenSSL::Crypto)
# the commit the build was configured from, for report.json's provenance
execute_process(COMMAND git -C ${PROJECT_SOURCE_DIR} rev-parse --short=12 HEAD OUTPUT_VARIABLE PHRENIC_GIT_HASH
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT PHRENIC_GIT_HASH)
  set(PHRENIC_GIT_HASH unknown)
endif()
set_source_files_properties(run_report.cpp PROPERTIES COMPILE_DEFINITIONS
                            "PHRENIC_VERSION=\"${PROJECT_VERSION}\";PHRENIC_GIT_HASH=\"${PHRENIC_GIT_HASH}\"")

add_executable(phrenic main.cpp fit_command.cpp predict_command.cpp)
target_link_libraries(phrenic PRIVATE phrenic_pipeline CLI11::CLI11)
