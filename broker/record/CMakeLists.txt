# broker/record: swarm-record, everything that crosses the bus into an MCAP file.
#   jetswarm_mcap    MCAP writer and streaming reader (no jetswarm knowledge; the report reads with it)
#   jetswarm_record  topics -> channels and FlatBuffers schemas, the receive loop
#   swarm-record     the command line
add_library(jetswarm_mcap STATIC crc32.cpp writer.cpp reader.cpp)
add_library(jetswarm::mcap ALIAS jetswarm_mcap)
target_include_directories(jetswarm_mcap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_mcap PUBLIC jetswarm::bus)  # for bus::Result only
jetswarm_target(jetswarm_mcap)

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
