# shared/: geometry, the clock, config, logging, the parameter model (and the bus, when present). Depends on nothing of ours.

# The static cross build (cross/): Debian ships spdlog, fmt and toml++ as shared libraries only, so there they
# are used header-only (jetswarm::spdlog, jetswarm::toml name whichever form this build uses).
option(JETSWARM_HEADER_ONLY_DEPS "Use spdlog, fmt and toml++ header-only (the static cross build)" ${CMAKE_CROSSCOMPILING})
add_library(jetswarm_spdlog INTERFACE)
add_library(jetswarm::spdlog ALIAS jetswarm_spdlog)
add_library(jetswarm_toml INTERFACE)
add_library(jetswarm::toml ALIAS jetswarm_toml)
if(JETSWARM_HEADER_ONLY_DEPS)
  find_package(fmt REQUIRED)
  find_package(Threads REQUIRED)
  # spdlog without SPDLOG_COMPILED_LIB is header-only; with external fmt, header-only too (FMT_HEADER_ONLY).
  target_compile_definitions(jetswarm_spdlog INTERFACE SPDLOG_FMT_EXTERNAL)
  target_include_directories(jetswarm_spdlog SYSTEM INTERFACE
                             $<TARGET_PROPERTY:spdlog::spdlog_header_only,INTERFACE_INCLUDE_DIRECTORIES>)
  target_link_libraries(jetswarm_spdlog INTERFACE fmt::fmt-header-only Threads::Threads)
  target_compile_definitions(jetswarm_toml INTERFACE TOML_HEADER_ONLY=1)
  target_include_directories(jetswarm_toml SYSTEM INTERFACE
                             $<TARGET_PROPERTY:tomlplusplus::tomlplusplus,INTERFACE_INCLUDE_DIRECTORIES>)
else()
  target_link_libraries(jetswarm_spdlog INTERFACE spdlog::spdlog)
  target_link_libraries(jetswarm_toml INTERFACE tomlplusplus::tomlplusplus)
endif()
add_library(jetswarm_geometry INTERFACE)
add_library(jetswarm::geometry ALIAS jetswarm_geometry)
target_include_directories(jetswarm_geometry INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/geometry/include)
target_link_libraries(jetswarm_geometry INTERFACE Eigen3::Eigen)

# Errors as values (header-only): jetswarm::Result<T>, jetswarm::Error, JETSWARM_TRY. The standard library only.
add_library(jetswarm_result INTERFACE)
add_library(jetswarm::result ALIAS jetswarm_result)
target_include_directories(jetswarm_result INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/result/include)

# The one monotonic clock (header-only): jetswarm::monotonic_s(). Never linked by firmware/control (time is an input).
add_library(jetswarm_time INTERFACE)
add_library(jetswarm::time ALIAS jetswarm_time)
target_include_directories(jetswarm_time INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/time/include)

# What every binary does at its edges: the stop signal (SIGINT/SIGTERM into one flag), the exit codes, and
# parsing the command line and running its command (logging set up, errors into exit codes).
# --version: jetswarm/version.hpp (kVersion) is generated from project()'s version, the one place it is written.
configure_file(process/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/process_generated/jetswarm/version.hpp @ONLY)
add_library(jetswarm_process STATIC process/stop_signal.cpp process/command_line.cpp)
add_library(jetswarm::process ALIAS jetswarm_process)
target_include_directories(jetswarm_process PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/process/include
                                                   ${CMAKE_CURRENT_BINARY_DIR}/process_generated)
target_link_libraries(jetswarm_process PRIVATE jetswarm_config jetswarm_log)
jetswarm_target(jetswarm_process)

add_library(jetswarm_config STATIC config/config.cpp)
add_library(jetswarm::config ALIAS jetswarm_config)
target_include_directories(jetswarm_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/config/include)
target_link_libraries(jetswarm_config PUBLIC jetswarm::toml)
jetswarm_target(jetswarm_config)

add_library(jetswarm_log STATIC log/log.cpp)
add_library(jetswarm::log ALIAS jetswarm_log)
target_include_directories(jetswarm_log PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/log/include)
target_link_libraries(jetswarm_log PUBLIC jetswarm::spdlog)
jetswarm_target(jetswarm_log)

add_subdirectory(bus)

# jetswarm::model: a robot's control configuration and its one table of keys (robot configs, scenarios,
# cmd/params, docs/CONFIG.md), and bus::FormationCmd <-> control::Formation once. The one part of shared/
# that knows the control library's types.
add_library(jetswarm_model STATIC model/control_config.cpp model/formation_command.cpp model/mode.cpp)
add_library(jetswarm::model ALIAS jetswarm_model)
target_include_directories(jetswarm_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/model/include)
target_link_libraries(jetswarm_model PUBLIC jetswarm::config jetswarm::bus jetswarm::control PRIVATE jetswarm::spdlog)  # spdlog: for fmt
jetswarm_target(jetswarm_model)

# MCAP (mcap.dev): the writer and the streaming reader, no jetswarm knowledge (swarm-record writes with it,
# swarm-sim report reads with it).
if(NOT JETSWARM_FIRMWARE_ONLY)
  add_library(jetswarm_mcap STATIC mcap/crc32.cpp mcap/writer.cpp mcap/reader.cpp)
  add_library(jetswarm::mcap ALIAS jetswarm_mcap)
  target_include_directories(jetswarm_mcap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/mcap/include)
  target_link_libraries(jetswarm_mcap PUBLIC jetswarm::bus)  # for bus::Result only
  jetswarm_target(jetswarm_mcap)
endif()

# jetswarm::foxglove: bus messages as Foxglove channels (JSON with the JSON Schemas of @foxglove/schemas,
# checked in under foxglove/schemas/ by foxglove/generate-schemas): swarm-record, swarm-sim and swarm-foxglove.
if(NOT JETSWARM_FIRMWARE_ONLY)
  find_package(nlohmann_json REQUIRED)
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/channels.json foxglove_table)
  string(JSON foxglove_n LENGTH "${foxglove_table}" channels)
  math(EXPR foxglove_last "${foxglove_n} - 1")
  set(foxglove_schema_files "")
  foreach(i RANGE ${foxglove_last})
    string(JSON s GET "${foxglove_table}" channels ${i} schema)
    list(APPEND foxglove_schema_files ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/schemas/${s}.json)
  endforeach()
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/channels.json)
  add_custom_command(
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/foxglove_channels.cpp
    COMMAND ${CMAKE_COMMAND} -DTABLE=${CMAKE_CURRENT_SOURCE_DIR}/foxglove/channels.json
            -DSCHEMAS=${CMAKE_CURRENT_SOURCE_DIR}/foxglove/schemas -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/foxglove_channels.cpp
            -P ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/embed_channels.cmake
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/channels.json ${foxglove_schema_files}
            ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/embed_channels.cmake
    COMMENT "embed foxglove channels"
    VERBATIM)
  # The group palette is the dashboard's (operator/dashboard/web/map.js), read from there: one copy of it.
  set(foxglove_map_js ${CMAKE_CURRENT_SOURCE_DIR}/../operator/dashboard/web/map.js)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${foxglove_map_js})
  file(STRINGS ${foxglove_map_js} palette_line REGEX "^const GROUP_COLOURS = ")
  string(REGEX MATCHALL "#[0-9a-fA-F]+" palette "${palette_line}")
  file(STRINGS ${foxglove_map_js} no_group_line REGEX "group == null \\? '#")
  string(REGEX MATCH "#[0-9a-fA-F]+" no_group "${no_group_line}")
  list(LENGTH palette palette_n)
  if(palette_n LESS 2 OR NOT no_group)
    message(FATAL_ERROR "no GROUP_COLOURS or no-group colour found in ${foxglove_map_js}")
  endif()
  list(TRANSFORM palette REPLACE "^#(.*)$" "0x\\1")
  list(JOIN palette ", " palette)
  string(REPLACE "#" "0x" no_group "${no_group}")
  file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/foxglove_generated/palette.hpp CONTENT
       "// Generated from operator/dashboard/web/map.js by shared/CMakeLists.txt; do not edit.\n#pragma once\n#include <array>\n#include <cstdint>\nnamespace jetswarm::foxglove {\ninline constexpr std::array<std::uint32_t, ${palette_n}> kGroupColours{${palette}};\ninline constexpr std::uint32_t kNoGroupColour = ${no_group};\n}  // namespace jetswarm::foxglove\n")
  add_library(jetswarm_foxglove STATIC foxglove/convert.cpp foxglove/mcap_sink.cpp ${CMAKE_CURRENT_BINARY_DIR}/foxglove_channels.cpp)
  add_library(jetswarm::foxglove ALIAS jetswarm_foxglove)
  target_include_directories(jetswarm_foxglove PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/include
                             PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/foxglove_generated)
  target_link_libraries(jetswarm_foxglove PUBLIC jetswarm::bus jetswarm::mcap PRIVATE jetswarm::model nlohmann_json::nlohmann_json)
  jetswarm_target(jetswarm_foxglove)
endif()
