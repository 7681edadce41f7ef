add_library(rbc_membrane
  src/terms.cpp
  src/membrane.cpp
  src/rest_shape.cpp
  src/metrics.cpp
  src/jacobian.cpp
  src/contact.cpp)
add_library(rbc::membrane ALIAS rbc_membrane)
target_include_directories(rbc_membrane PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(rbc_membrane PUBLIC Eigen3::Eigen PRIVATE $<BUILD_INTERFACE:rbc_warnings>)
