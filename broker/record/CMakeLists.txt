# broker/record: swarm-record, everything that crosses the bus into an MCAP file (the file format itself
# is jetswarm::mcap, shared/mcap).
#   jetswarm_record  topics -> channels and FlatBuffers schemas, the receive loop
#   jetswarm_record_cli  the command line (options, the recording until a signal)
#   swarm-record     main.cpp: registers it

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
target_link_libraries(jetswarm_record PUBLIC jetswarm::mcap jetswarm::bus PRIVATE jetswarm::foxglove)
jetswarm_target(jetswarm_record)

add_library(jetswarm_record_cli STATIC cli.cpp)
add_library(jetswarm::record_cli ALIAS jetswarm_record_cli)
target_link_libraries(jetswarm_record_cli PUBLIC jetswarm::record CLI11::CLI11 PRIVATE jetswarm::log jetswarm::process)
jetswarm_target(jetswarm_record_cli)

add_executable(swarm-record main.cpp)
target_link_libraries(swarm-record PRIVATE jetswarm::record_cli jetswarm::process)
jetswarm_target(swarm-record)
jetswarm_program(swarm-record camera-pc)
