#include "jetswarm/command_line.hpp"

#include <cstdio>
#include <stdexcept>

#include "jetswarm/config.hpp"
#include "jetswarm/exit_code.hpp"
#include "jetswarm/log.hpp"
#include "jetswarm/stop_signal.hpp"

namespace jetswarm {

int run_command(const std::string& program, const std::string& log_level, const std::function<int()>& command) {
  if (!setup_logging(program, log_level)) {
    std::fprintf(stderr, "%s: unknown --log-level '%s'\n", program.c_str(), log_level.c_str());
    return kExitBadInput;
  }
  if (!command) {
    std::fprintf(stderr, "%s: no command given (try --help)\n", program.c_str());
    return kExitBadInput;
  }
  install_stop_signal_handlers();
  try {
    return command();
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "%s: %s\n", program.c_str(), e.what());
    return kExitBadInput;
  } catch (const std::invalid_argument& e) {  // swarm-fw's checks of --board, --bus and --address
    std::fprintf(stderr, "%s: %s\n", program.c_str(), e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", program.c_str(), e.what());
    return kExitFailed;
  }
}

}  // namespace jetswarm
