// LinuxI2cBus through libi2c and the kernel's i2c-dev interface, emulated at open/ioctl/close.
#include <linux/i2c-dev.h>
#include <linux/i2c.h>

#include <cerrno>
#include <string>
#include <vector>

#include "jetswarm/drivers/linux_i2c_bus.hpp"
#include "rig.hpp"

using namespace jetswarm::drivers;

namespace {

// The error of a transfer that must fail.
template <class T>
jetswarm::Error failure_of(const jetswarm::Result<T>& r) {
  REQUIRE_FALSE(r.ok());
  return r.error();
}

}  // namespace

TEST_CASE("opening a bus that is not there fails with ENOENT, naming the bus and the Jetson bus numbers") {
  fake::Rig rig;
  auto bus = LinuxI2cBus::open(7);
  REQUIRE_FALSE(bus.ok());
  CHECK(bus.error().code == ENOENT);
  const std::string& m = bus.error().message;
  CHECK(m.find("i2c bus 7 (/dev/i2c-7)") != std::string::npos);
  CHECK(m.find("ENOENT") != std::string::npos);
  CHECK(m.find("Orin Nano: bus 7") != std::string::npos);
}

TEST_CASE("opening a bus without permission hints at the i2c group") {
  fake::Rig rig;
  rig.devices().deny_open(1, EACCES);
  auto bus = LinuxI2cBus::open(1);
  REQUIRE_FALSE(bus.ok());
  CHECK(bus.error().code == EACCES);
  CHECK(bus.error().message.find("i2c group") != std::string::npos);
}

TEST_CASE("a byte write is one SMBus byte-data transfer to the selected address") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  REQUIRE(bus->write_byte_data(0x60, 0x01, 0x04).ok());
  const auto& t = rig.devices().transfers();
  REQUIRE(t.size() == 1);
  CHECK(t[0].bus == 1);
  CHECK(t[0].address == 0x60);
  CHECK_FALSE(t[0].read);
  CHECK(t[0].size == I2C_SMBUS_BYTE_DATA);
  CHECK(t[0].command == 0x01);
  CHECK(t[0].data == 0x04);
  CHECK(rig.pca->reg(0x01) == 0x04);
}

TEST_CASE("the address is selected with I2C_SLAVE only when it changes") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  REQUIRE(bus->write_byte_data(0x60, 0x06, 0).ok());
  REQUIRE(bus->write_byte_data(0x60, 0x07, 0).ok());
  CHECK(rig.devices().slave_ioctls() == 1);
  REQUIRE(bus->read_word_data(0x41, 0x02, ByteOrder::msb_first).ok());
  CHECK(rig.devices().slave_ioctls() == 2);
}

TEST_CASE("a failing transfer is tried 1 + retries times if its error is transient, once if not, and reported") {
  const std::vector<std::string> nack_report = {"i2c bus 1 (/dev/i2c-1), address 0x60", "register 0x06",
                                                "after 4 attempts", "EREMOTEIO"};
  // The device fails every transfer with `error`; `read`: the transfer is a byte read, else a byte write.
  const struct {
    const char* given;
    int retries;
    int error;
    bool read;
    std::size_t attempts;
    std::vector<std::string> in_message;
  } cases[] = {
      {"a NACK (EREMOTEIO), 3 retries: reported naming bus, address and register", 3, EREMOTEIO, false, 4, nack_report},
      {"ENXIO on a read, 2 retries: retried and reported like EREMOTEIO", 2, ENXIO, true, 3, {"ENXIO"}},
      {"a NACK with retries = 0: tried once", 0, EREMOTEIO, false, 1, {"after 1 attempt:"}},
      {"EOPNOTSUPP, 3 retries: not transient, so not retried", 3, EOPNOTSUPP, false, 1, {}},
  };
  for (const auto& c : cases) {
    CAPTURE(c.given);
    fake::Rig rig;
    auto bus = rig.open_bus(c.retries);
    rig.devices().fail_next(100, c.error);
    const jetswarm::Error e =
        c.read ? failure_of(bus->read_byte_data(0x60, 0x06)) : failure_of(bus->write_byte_data(0x60, 0x06, 0x00));
    CHECK(rig.devices().transfers().size() == c.attempts);
    CHECK(e.code == c.error);
    for (const auto& part : c.in_message) CHECK_MESSAGE(e.message.find(part) != std::string::npos, part);
  }
}

TEST_CASE("a transient error that clears within the retries is not seen by the caller") {
  fake::Rig rig;
  auto bus = rig.open_bus(3);
  rig.devices().fail_next(2, EREMOTEIO);
  REQUIRE(bus->write_byte_data(0x60, 0x01, 0x04).ok());
  CHECK(rig.devices().transfers().size() == 3);
  CHECK(rig.pca->reg(0x01) == 0x04);
}

TEST_CASE("an address where nothing answers is reported, not retried forever") {
  fake::Rig rig;
  auto bus = rig.open_bus(3);
  auto r = bus->write_byte_data(0x61, 0x00, 0x00);
  REQUIRE_FALSE(r.ok());
  CHECK(r.error().message.find("address 0x61") != std::string::npos);
  CHECK(rig.devices().transfers().size() == 4);
}

TEST_CASE("the bus closes its descriptor when destroyed") {
  fake::Rig rig;
  {
    auto bus = rig.open_bus();
    CHECK(rig.devices().open_fds() == 1);
  }
  CHECK(rig.devices().open_fds() == 0);
}

TEST_CASE("a most-significant-byte-first word is byte-swapped on the wire") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  REQUIRE(bus->write_word_data(0x41, 0x05, 0x1000, ByteOrder::msb_first).ok());
  const auto& t = rig.devices().transfers();
  REQUIRE(t.size() == 1);
  CHECK(t[0].size == I2C_SMBUS_WORD_DATA);
  CHECK(t[0].data == 0x0010);  // SMBus sends the low byte first: 0x10 then 0x00
  CHECK(rig.ina->reg(0x05) == 0x1000);
}

TEST_CASE("the trace prints one line per transfer: W <bus> 0x<addr> 0x<reg> 0x<value>") {
  fake::Rig rig;
  auto bus = rig.open_bus(0);
  std::vector<std::string> lines;
  bus->set_trace([&](const I2cTransfer& t) { lines.push_back(format_trace_line(t)); });
  REQUIRE(bus->write_byte_data(0x60, 0x01, 0x04).ok());
  REQUIRE(bus->read_byte_data(0x60, 0x01).ok());
  REQUIRE(bus->write_word_data(0x41, 0x00, 0x3EEF, ByteOrder::msb_first).ok());
  rig.devices().fail_next(1, EREMOTEIO);
  REQUIRE_FALSE(bus->write_byte_data(0x60, 0x06, 0xAB).ok());
  REQUIRE(lines.size() == 4);
  CHECK(lines[0] == "W 1 0x60 0x01 0x04");
  CHECK(lines[1] == "R 1 0x60 0x01 0x04");
  CHECK(lines[2] == "W 1 0x41 0x00 0x3eef");
  CHECK(lines[3].rfind("W 1 0x60 0x06 0xab failed: ", 0) == 0);
}

TEST_CASE("a probe finds the devices that answer and no others") {
  fake::Rig rig;
  auto bus = rig.open_bus();
  std::vector<int> found;
  for (int a = 0x03; a <= 0x77; ++a) {
    auto r = bus->probe(static_cast<std::uint8_t>(a));
    REQUIRE(r.ok());
    if (r.value() == ProbeResult::present) found.push_back(a);
  }
  CHECK(found == std::vector<int>{0x41, 0x60, 0x70});
}
