# CMake toolchain for the Jetsons (aarch64, JetPack 4.6 to 6: glibc 2.27 and newer) with Debian's
# g++-aarch64-linux-gnu. Libraries come from Debian's arm64 multiarch packages (/usr/lib/aarch64-linux-gnu,
# headers in /usr/include) and from the static dependencies cross/build-deps builds (JETSWARM_XDEPS_PREFIX).
# Executables are linked fully static: a static binary carries its own glibc, so it starts on every JetPack.
# Programs (flatc, python3) are the host's; tests run under qemu-aarch64 (CMAKE_CROSSCOMPILING_EMULATOR).
#   cmake -S . -B build-cross -G Ninja -DCMAKE_TOOLCHAIN_FILE=cross/aarch64-linux-gnu.cmake \
#         -DJETSWARM_XDEPS_PREFIX=$PWD/build-xdeps/aarch64 -DJETSWARM_FIRMWARE_ONLY=ON -DJETSWARM_BENCHMARKS=OFF
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# The prefix of the libraries cross/build-deps built (libzmq without libsodium/PGM/NORM/GSSAPI).
set(JETSWARM_XDEPS_PREFIX "" CACHE PATH "Install prefix of cross/build-deps (static aarch64 libzmq)")
if(NOT JETSWARM_XDEPS_PREFIX AND DEFINED ENV{JETSWARM_XDEPS_PREFIX})
  set(JETSWARM_XDEPS_PREFIX "$ENV{JETSWARM_XDEPS_PREFIX}" CACHE PATH "" FORCE)
endif()
# try_compile projects see the toolchain file again, without the cache: pass the prefix on.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES JETSWARM_XDEPS_PREFIX)
if(JETSWARM_XDEPS_PREFIX)
  list(PREPEND CMAKE_PREFIX_PATH "${JETSWARM_XDEPS_PREFIX}")
endif()

# Search the cross toolchain's own root and the multiarch paths of this machine (both: the arm64 -dev packages
# live under /usr with their architecture in the path); never run a target program found there.
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu ${JETSWARM_XDEPS_PREFIX})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
# Static archives only: a stray .so would make the binary depend on this machine's newer glibc.
set(CMAKE_FIND_LIBRARY_SUFFIXES .a)

set(CMAKE_EXE_LINKER_FLAGS_INIT "-static")
# The target's glibc is in the binary; qemu needs no sysroot for a static program, -L only helps dynamic ones.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L /usr/aarch64-linux-gnu)
