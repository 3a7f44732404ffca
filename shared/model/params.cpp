#include "jetswarm/model/params.hpp"

#include <array>
#include <cmath>
#include <cstdio>

namespace jetswarm::model {

namespace {

// Bounds: the gains of the formation laws (DESIGN 3.2, docs/CONTROL.md). Above 10 1/s a 0.1 m error
// already asks for 1 m/s, ten times a JetBot's top speed: the follower would only bang between the
// wheel limits. The integral gains stay below 5 1/s^2 for the same reason (their output is clamped too).
constexpr std::array<LiveParam, 4> kLiveParams{{
    {"k_l_per_s", "1/s", "formation: proportional gain on the separation error l", 1.0, 0.0, true, 10.0},
    {"k_psi_per_s", "1/s", "formation: proportional gain on the bearing error psi (l-psi)", 1.0, 0.0, true, 10.0},
    {"ki_l_per_s2", "1/s^2", "formation: integral gain on l (0 = the paper's law)", 0.3, 0.0, false, 5.0},
    {"ki_psi_per_s2", "1/s^2", "formation: integral gain on psi (0 = the paper's law)", 0.3, 0.0, false, 5.0},
}};

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

std::span<const LiveParam> live_params() { return kLiveParams; }

const LiveParam* find_live_param(std::string_view name) {
  for (const auto& p : kLiveParams)
    if (p.name == name) return &p;
  return nullptr;
}

std::string interval(const LiveParam& p) {
  return (p.min_open ? "(" : "[") + number(p.min) + ", " + number(p.max) + "]";
}

std::string live_param_names() {
  std::string list;
  for (const auto& p : kLiveParams) list += (list.empty() ? "" : ", ") + std::string(p.name);
  return list;
}

std::optional<std::string> refuse_live_param(std::string_view name, double value) {
  const LiveParam* p = find_live_param(name);
  if (p == nullptr) return "unknown parameter '" + std::string(name) + "' (known: " + live_param_names() + ")";
  const bool in = std::isfinite(value) && (p->min_open ? value > p->min : value >= p->min) && value <= p->max;
  if (in) return std::nullopt;
  return std::string(name) + " = " + number(value) + " not in " + interval(*p) + " " + std::string(p->unit);
}

}  // namespace jetswarm::model
