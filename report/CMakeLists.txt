# The HTML report: its page (html.cpp) and its pictures (render.cpp; OpenCV draws them, privately:
# it appears in no header).
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
add_library(phrenic_report html.cpp render.cpp)
target_include_directories(phrenic_report PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(phrenic_report SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(phrenic_report PUBLIC phrenic_io Eigen3::Eigen nlohmann_json::nlohmann_json PRIVATE ${OpenCV_LIBS})
