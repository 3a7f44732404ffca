// An I2C bus as the chip drivers see it: SMBus byte and word transfers to a 7-bit address.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "jetswarm/result.hpp"

namespace jetswarm::drivers {

/// How a chip puts a 16-bit register on the wire. SMBus words are least significant byte first;
/// the INA219 (datasheet 8.5.1) and many sensors send the most significant byte first.
enum class ByteOrder { lsb_first, msb_first };

/// One transfer, as shown by `--i2c-trace`.
struct I2cTransfer {
  enum class Kind { write, read };
  Kind kind = Kind::write;
  int bus = 0;
  std::uint8_t address = 0;
  std::uint8_t reg = 0;
  std::uint16_t value = 0;  // for words in the chip's byte order (what its datasheet shows)
  int width_bytes = 1;
  bool ok = true;
  std::string error;  // when !ok
};

/// "W 1 0x60 0x06 0x00" (one transfer a line; reads start with R; a word prints 4 hex digits; a failed
/// transfer ends with " failed: <reason>").
std::string format_trace_line(const I2cTransfer& transfer);

using I2cTraceSink = std::function<void(const I2cTransfer&)>;

/// What answered a probe of one address (like i2cdetect's cells: an address, "--" or "UU").
enum class ProbeResult { absent, present, busy };

/// The bus interface the chip drivers use. Implementations: LinuxI2cBus (/dev/i2c-N through libi2c)
/// and EmulatedI2cBus (in-process chip models for --dry-run). Calls on one bus are not thread-safe.
class I2cBus {
 public:
  virtual ~I2cBus() = default;
  I2cBus(const I2cBus&) = delete;
  I2cBus& operator=(const I2cBus&) = delete;

  Result<> write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value);
  Result<std::uint8_t> read_byte_data(std::uint8_t address, std::uint8_t reg);
  Result<> write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value, ByteOrder order);
  Result<std::uint16_t> read_word_data(std::uint8_t address, std::uint8_t reg, ByteOrder order);
  /// Whether a device acknowledges at `address`, with an SMBus receive-byte (as `i2cdetect -r` does;
  /// it cannot change a PCA9685's or INA219's state). Not retried and not traced.
  Result<ProbeResult> probe(std::uint8_t address);

  /// The N of /dev/i2c-N.
  int number() const { return number_; }
  /// For messages: "/dev/i2c-1", or "emulated i2c-1".
  virtual std::string name() const = 0;

  /// Every transfer after this call is also given to `sink` (empty: tracing off).
  void set_trace(I2cTraceSink sink) { trace_ = std::move(sink); }

 protected:
  explicit I2cBus(int number) : number_(number) {}

  // SMBus semantics: a word is least significant byte first.
  virtual Result<> do_write_byte_data(std::uint8_t address, std::uint8_t reg, std::uint8_t value) = 0;
  virtual Result<std::uint8_t> do_read_byte_data(std::uint8_t address, std::uint8_t reg) = 0;
  virtual Result<> do_write_word_data(std::uint8_t address, std::uint8_t reg, std::uint16_t value) = 0;
  virtual Result<std::uint16_t> do_read_word_data(std::uint8_t address, std::uint8_t reg) = 0;
  virtual Result<ProbeResult> do_probe(std::uint8_t address) = 0;

 private:
  void trace(I2cTransfer::Kind kind, std::uint8_t address, std::uint8_t reg, std::uint16_t value, int width,
             const Error* error) const;

  int number_;
  I2cTraceSink trace_;
};

/// "i2c bus 1 (/dev/i2c-1), address 0x60": the prefix of every driver message about a device.
std::string describe_device(const I2cBus& bus, std::uint8_t address);

/// "0x60", "0x06".
std::string hex8(unsigned value);

}  // namespace jetswarm::drivers
