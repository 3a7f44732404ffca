# shared/: geometry, config, logging (and the bus, when present). Depends on nothing of ours.
add_library(jetswarm_geometry INTERFACE)
add_library(jetswarm::geometry ALIAS jetswarm_geometry)
target_include_directories(jetswarm_geometry INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/geometry/include)
target_link_libraries(jetswarm_geometry INTERFACE Eigen3::Eigen)

add_library(jetswarm_config STATIC config/config.cpp)
add_library(jetswarm::config ALIAS jetswarm_config)
target_include_directories(jetswarm_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/config/include)
target_link_libraries(jetswarm_config PUBLIC tomlplusplus::tomlplusplus)
jetswarm_target(jetswarm_config)

add_library(jetswarm_log STATIC log/log.cpp)
add_library(jetswarm::log ALIAS jetswarm_log)
target_include_directories(jetswarm_log PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/log/include)
target_link_libraries(jetswarm_log PUBLIC spdlog::spdlog)
jetswarm_target(jetswarm_log)

foreach(part bus)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
