#include "jetswarm/drivers/i2c_bus.hpp"

#include <cstdio>

namespace jetswarm::drivers {

namespace {

std::uint16_t swap_bytes(std::uint16_t w) { return static_cast<std::uint16_t>((w >> 8) | (w << 8)); }

}  // namespace

std::string hex8(unsigned value) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "0x%02x", value & 0xFFu);
  return buf;
}

std::string describe_device(const I2cBus& bus, std::uint8_t address) {
  return "i2c bus " + std::to_string(bus.number()) + " (" + bus.name() + "), address " + hex8(address);
}

std::string format_trace_line(const I2cTransfer& t) {
  char buf[64];
  if (t.width_bytes == 2) {
    std::snprintf(buf, sizeof buf, "%c %d 0x%02x 0x%02x 0x%04x", t.kind == I2cTransfer::Kind::write ? 'W' : 'R', t.bus,
                  static_cast<unsigned>(t.address), static_cast<unsigned>(t.reg), static_cast<unsigned>(t.value));
  } else {
    std::snprintf(buf, sizeof buf, "%c %d 0x%02x 0x%02x 0x%02x", t.kind == I2cTransfer::Kind::write ? 'W' : 'R', t.bus,
                  static_cast<unsigned>(t.address), static_cast<unsigned>(t.reg),
                  static_cast<unsigned>(t.value & 0xFFu));
  }
  std::string line = buf;
  if (!t.ok) line += " failed: " + t.error;
  return line;
}

void I2cBus::trace(I2cTransfer::Kind kind, std::uint8_t address, std::uint8_t reg, std::uint16_t value, int width,
                   const Error* error) const {
  if (!trace_) return;
  I2cTransfer t;
  t.kind = kind;
  t.bus = number_;
  t.address = address;
  t.reg = reg;
  t.value = value;
  t.width_bytes = width;
  t.ok = error == nullptr;
  if (error != nullptr) t.error = error->message;
  trace_(t);
}

Result<> I2cBus::write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value) {
  auto r = do_write_byte_data(address, reg, value);
  trace(I2cTransfer::Kind::write, address, reg, value, 1, r.ok() ? nullptr : &r.error());
  return r;
}

Result<std::uint8_t> I2cBus::read_byte_data(std::uint8_t address, std::uint8_t reg) {
  auto r = do_read_byte_data(address, reg);
  trace(I2cTransfer::Kind::read, address, reg, r.ok() ? r.value() : 0, 1, r.ok() ? nullptr : &r.error());
  return r;
}

Result<> I2cBus::write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value, ByteOrder order) {
  auto r = do_write_word_data(address, reg, order == ByteOrder::msb_first ? swap_bytes(value) : value);
  trace(I2cTransfer::Kind::write, address, reg, value, 2, r.ok() ? nullptr : &r.error());
  return r;
}

Result<std::uint16_t> I2cBus::read_word_data(std::uint8_t address, std::uint8_t reg, ByteOrder order) {
  auto r = do_read_word_data(address, reg);
  if (!r.ok()) {
    trace(I2cTransfer::Kind::read, address, reg, 0, 2, &r.error());
    return r;
  }
  const std::uint16_t value = order == ByteOrder::msb_first ? swap_bytes(r.value()) : r.value();
  trace(I2cTransfer::Kind::read, address, reg, value, 2, nullptr);
  return value;
}

Result<ProbeResult> I2cBus::probe(std::uint8_t address) { return do_probe(address); }

}  // namespace jetswarm::drivers
