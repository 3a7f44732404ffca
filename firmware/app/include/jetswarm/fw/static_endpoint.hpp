// Broker endpoints for the static swarm-fw (the Jetson build, docs/DEPLOY.md).
#pragma once

#include <string>
#include <string_view>

#include "jetswarm/fw/run_config.hpp"
#include "jetswarm/result.hpp"

namespace jetswarm::fw {

/// The endpoint with its host name replaced by the address the hosts file gives it. A statically linked swarm-fw
/// carries its own glibc and cannot load the system's NSS modules (mDNS `.local` names, systemd-resolved), so a
/// name is looked up here, in the hosts file only, and never reaches getaddrinfo. IP addresses, `*` and
/// non-tcp endpoints pass unchanged; a name that is not in the file is an error saying what to do.
jetswarm::Result<std::string> resolve_endpoint_host(std::string_view endpoint,
                                                    const std::string& hosts_file = "/etc/hosts");

/// True when this program is statically linked (no dynamic section): then names must go through
/// resolve_endpoint_host.
bool statically_linked();

/// In a statically linked swarm-fw, the config's frontend, backend and wheels endpoints through
/// resolve_endpoint_host (elsewhere nothing changes). False, with the reason logged, for a name not in
/// /etc/hosts: bad input.
bool resolve_static_endpoints(RunConfig& config);

}  // namespace jetswarm::fw
