# broker/: swarm-broker (XSUB/XPUB proxy + last-value cache) over a library, and swarm-record.
add_library(jetswarm_broker STATIC broker.cpp auth.cpp connections.cpp estop.cpp latch.cpp latched_slots.cpp latched_store.cpp
                                   peer_sync.cpp persister.cpp state_file.cpp stats.cpp subscribers.cpp)
add_library(jetswarm::broker ALIAS jetswarm_broker)
target_include_directories(jetswarm_broker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_broker PUBLIC jetswarm::bus PRIVATE jetswarm::bus_wire)
jetswarm_target(jetswarm_broker)

# swarm-broker's command line (options, --config, keygen); main.cpp only registers it.
add_library(jetswarm_broker_cli STATIC cli.cpp)
add_library(jetswarm::broker_cli ALIAS jetswarm_broker_cli)
target_link_libraries(jetswarm_broker_cli PUBLIC jetswarm::broker CLI11::CLI11 PRIVATE jetswarm::config jetswarm::log jetswarm::process)
jetswarm_target(jetswarm_broker_cli)

add_executable(swarm-broker main.cpp)
target_link_libraries(swarm-broker PRIVATE jetswarm::broker_cli jetswarm::process)
jetswarm_target(swarm-broker)
jetswarm_program(swarm-broker camera-pc)

add_subdirectory(record)
