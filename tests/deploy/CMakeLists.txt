# tests/deploy: scripts/deploy against a local sshd on loopback, installing the aarch64 swarm-fw into folders
# standing in for robots' roots (the target's checks run it through qemu-aarch64). Cross build only: it deploys
# the Jetson binary. Skipped (77) without sshd or root.
if(CMAKE_CROSSCOMPILING AND TARGET swarm-fw)
  add_test(NAME "deploy: over ssh on loopback into a stand-in root"
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deploy_test.sh $<TARGET_FILE:swarm-fw> ${PROJECT_SOURCE_DIR})
  set_tests_properties("deploy: over ssh on loopback into a stand-in root" PROPERTIES
                       TIMEOUT 120 SKIP_RETURN_CODE 77 LABELS deploy)
endif()
