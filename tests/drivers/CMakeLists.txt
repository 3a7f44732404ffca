# tests/drivers: the drivers through the real LinuxI2cBus and libi2c, with the chips emulated at the
# system-call boundary (fake_i2c_dev.cpp): open/ioctl/close are link-time wrapped, which works for static
# and qemu-user builds where LD_PRELOAD does not. libi2c is linked statically (firmware/drivers) so that
# its own ioctl(I2C_SMBUS) call is wrapped too.
add_jetswarm_test(test_drivers
  SOURCES test_main.cpp fake_i2c_dev.cpp test_linux_i2c_bus.cpp test_pca9685.cpp test_motor_board.cpp
          test_wheel_drive.cpp test_ina219.cpp test_motor_stop.cpp
  LIBS jetswarm::drivers jetswarm::fw_cli
  LABELS drivers)
target_link_options(test_drivers PRIVATE -Wl,--wrap=open -Wl,--wrap=ioctl -Wl,--wrap=close)
