# broker/record: swarm-record, everything that crosses the bus into an MCAP file (the file format itself
# is jetswarm::mcap, shared/mcap).
#   jetswarm_record  topics -> channels and FlatBuffers schemas, the receive loop
#   swarm-record     the command line

# The binary schema from shared/bus, as a byte array compiled in.
set(_schema_cpp ${CMAKE_CURRENT_BINARY_DIR}/binary_schema.cpp)
add_custom_command(
  OUTPUT ${_schema_cpp}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${JETSWARM_BUS_BFBS} -DOUTPUT=${_schema_cpp}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_schema.cmake
  DEPENDS ${JETSWARM_BUS_BFBS} jetswarm_bus_schema ${CMAKE_CURRENT_SOURCE_DIR}/embed_schema.cmake
  COMMENT "embed jetswarm.bfbs")

add_library(jetswarm_record STATIC recorder.cpp ${_schema_cpp})
add_library(jetswarm::record ALIAS jetswarm_record)
target_include_directories(jetswarm_record PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_record PUBLIC jetswarm::mcap jetswarm::bus)
jetswarm_target(jetswarm_record)

add_executable(swarm-record main.cpp)
target_link_libraries(swarm-record PRIVATE jetswarm::record jetswarm::log jetswarm::process CLI11::CLI11)
target_compile_definitions(swarm-record PRIVATE JETSWARM_VERSION="${PROJECT_VERSION}")
jetswarm_target(swarm-record)
