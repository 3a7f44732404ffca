# tests/cross: what the static aarch64 swarm-fw relies on (CURVE without libsodium, names without NSS), in every
# build; in the cross build also the binary itself: ELF aarch64, static (or glibc <= 2.27), --version under qemu.
add_jetswarm_test(test_cross SOURCES test_cross.cpp LIBS jetswarm::fw_app jetswarm::bus TIMEOUT 60)
if(CMAKE_CROSSCOMPILING)
  target_compile_definitions(test_cross PRIVATE JETSWARM_EXPECT_STATIC)
endif()

if(CMAKE_CROSSCOMPILING AND TARGET swarm-fw)
  add_test(NAME "cross: swarm-fw is ELF aarch64, static or glibc <= 2.27"
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_binary.sh $<TARGET_FILE:swarm-fw> 2.27)
  # COMMAND is the target: ctest runs it through CMAKE_CROSSCOMPILING_EMULATOR (qemu-aarch64).
  add_test(NAME "cross: swarm-fw --version under qemu-aarch64" COMMAND swarm-fw --version)
  set_tests_properties("cross: swarm-fw --version under qemu-aarch64" PROPERTIES
                       PASS_REGULAR_EXPRESSION "^swarm-fw [0-9.]+ \\(aarch64, ")
  set_tests_properties("cross: swarm-fw is ELF aarch64, static or glibc <= 2.27"
                       "cross: swarm-fw --version under qemu-aarch64" PROPERTIES TIMEOUT 30 LABELS cross)
endif()
