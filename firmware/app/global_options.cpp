#include "jetswarm/fw/global_options.hpp"

#include <cstdio>
#include <stdexcept>

namespace jetswarm::fw {

BoardConfig resolve_board_config(const GlobalOptions& o) {
  BoardConfig c = o.config_path.empty() ? BoardConfig{} : load_board_config_file(o.config_path);
  if (!o.board.empty()) {
    const auto kind = parse_board_kind(o.board);
    if (!kind)
      throw std::invalid_argument("--board " + o.board + ": must be adafruit, waveshare, waveshare-hat or sim");
    if (*kind != c.kind && !o.address) c.address.reset();  // the new board's own address
    c.kind = *kind;
  }
  if (o.bus) {
    if (*o.bus < 0 || *o.bus > 255) throw std::invalid_argument("--bus " + std::to_string(*o.bus) + ": must be 0..255");
    c.bus = *o.bus;
  }
  if (o.address) {
    if (*o.address < 0x03 || *o.address > 0x77) {
      throw std::invalid_argument("--address " + std::to_string(*o.address) + ": must be a 7-bit address 0x03..0x77");
    }
    c.address = static_cast<std::uint8_t>(*o.address);
  }
  return c;
}

HardwareOptions hardware_options(const GlobalOptions& o) {
  HardwareOptions h;
  h.dry_run = o.dry_run;
  if (o.i2c_trace) {
    h.trace = [](const drivers::I2cTransfer& t) {
      std::printf("%s\n", drivers::format_trace_line(t).c_str());
      std::fflush(stdout);
    };
  }
  return h;
}

}  // namespace jetswarm::fw
