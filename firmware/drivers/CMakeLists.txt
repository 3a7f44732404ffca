# firmware/drivers: the chips (PCA9685, INA219), the motor board maps and the Linux I2C bus over libi2c.
# No control, no message bus, no OpenCV (DESIGN §2); stays linkable into a static aarch64 swarm-fw.

# libi2c statically: the static firmware build needs it, and the tests' -Wl,--wrap=ioctl only reaches
# libi2c's own ioctl call when its object is linked into the executable.
find_library(JETSWARM_LIBI2C_STATIC NAMES libi2c.a)
if(NOT JETSWARM_LIBI2C_STATIC)
  find_library(JETSWARM_LIBI2C_STATIC NAMES i2c REQUIRED)
  message(WARNING "libi2c.a not found (Debian: libi2c-dev); linking ${JETSWARM_LIBI2C_STATIC}: the syscall-level tests cannot wrap it")
endif()

add_library(jetswarm_drivers STATIC
  i2c_bus.cpp
  linux_i2c_bus.cpp
  emulated_i2c_bus.cpp
  pca9685.cpp
  motor_board.cpp
  wheel_drive.cpp
  ina219.cpp)
add_library(jetswarm::drivers ALIAS jetswarm_drivers)
target_include_directories(jetswarm_drivers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jetswarm_drivers PUBLIC jetswarm::result PRIVATE ${JETSWARM_LIBI2C_STATIC})
jetswarm_target(jetswarm_drivers)
