# operator/: the operator's tools, swarmctl (command line) and swarm-dashboard (web page); both check
# their commands with jetswarm::command_checks (dashboard/checks) and deliver them with
# jetswarm::command_delivery (delivery/).
add_subdirectory(delivery)
add_subdirectory(dashboard)
add_subdirectory(swarmctl)
