# shared/bus: the wire schema (FlatBuffers, generated at build time for C++ and Python) and the
# client library every process uses to talk through swarm-broker.
find_package(FlatBuffers REQUIRED)
find_package(cppzmq REQUIRED)
# flatc runs on the build machine: a cross build's arm64 FlatBuffers package has no usable flatc for it.
if(CMAKE_CROSSCOMPILING OR NOT TARGET flatbuffers::flatc)
  find_program(JETSWARM_FLATC flatc REQUIRED)
else()
  set(JETSWARM_FLATC flatbuffers::flatc)
endif()

set(JETSWARM_BUS_SCHEMA ${CMAKE_CURRENT_SOURCE_DIR}/schema/jetswarm.fbs CACHE INTERNAL "")
set(JETSWARM_BUS_GENERATED_DIR ${CMAKE_CURRENT_BINARY_DIR}/generated CACHE INTERNAL "")

add_custom_command(
  OUTPUT ${JETSWARM_BUS_GENERATED_DIR}/jetswarm_generated.h
  COMMAND ${JETSWARM_FLATC} --cpp -o ${JETSWARM_BUS_GENERATED_DIR} ${JETSWARM_BUS_SCHEMA}
  DEPENDS ${JETSWARM_BUS_SCHEMA}
  COMMENT "flatc --cpp jetswarm.fbs")
# The binary schema (reflection .bfbs): what MCAP's `flatbuffer` schema encoding embeds (swarm-record).
set(JETSWARM_BUS_BFBS ${JETSWARM_BUS_GENERATED_DIR}/jetswarm.bfbs CACHE INTERNAL "")
add_custom_command(
  OUTPUT ${JETSWARM_BUS_BFBS}
  COMMAND ${JETSWARM_FLATC} --schema -b --bfbs-comments -o ${JETSWARM_BUS_GENERATED_DIR} ${JETSWARM_BUS_SCHEMA}
  DEPENDS ${JETSWARM_BUS_SCHEMA}
  COMMENT "flatc --schema -b jetswarm.fbs")
add_custom_target(jetswarm_bus_schema DEPENDS
  ${JETSWARM_BUS_GENERATED_DIR}/jetswarm_generated.h ${JETSWARM_BUS_BFBS})

add_library(jetswarm_bus STATIC topics.cpp codec.cpp codec_encode.cpp codec_external.cpp rejections.cpp client.cpp curve.cpp fusion.cpp clock_sync.cpp duplicates.cpp
  endpoint.cpp estop_latch.cpp connection_watch.cpp)
add_library(jetswarm::bus ALIAS jetswarm_bus)
add_dependencies(jetswarm_bus jetswarm_bus_schema)
target_include_directories(jetswarm_bus
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${JETSWARM_BUS_GENERATED_DIR})
target_link_libraries(jetswarm_bus PUBLIC jetswarm::geometry jetswarm::result cppzmq jetswarm::spdlog PRIVATE flatbuffers::flatbuffers)
jetswarm_target(jetswarm_bus)

# The generated C++ header, for the broker's own state file (it stores payloads it never decodes).
add_library(jetswarm_bus_wire INTERFACE)
add_library(jetswarm::bus_wire ALIAS jetswarm_bus_wire)
add_dependencies(jetswarm_bus_wire jetswarm_bus_schema)
target_include_directories(jetswarm_bus_wire INTERFACE ${JETSWARM_BUS_GENERATED_DIR})
target_link_libraries(jetswarm_bus_wire INTERFACE flatbuffers::flatbuffers)
