// Command-line checks shared by the operator tools (swarmctl, swarm-dashboard): CLI11's Range lets
// NaN through (every comparison with it is false), so number options use finite_in.
#pragma once

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <string>

namespace jetswarm::checks {

inline std::string interval_text(double lo, double hi, bool lo_open) {
  return std::string(lo_open ? "(" : "[") + CLI::detail::to_string(lo) + ", " + CLI::detail::to_string(hi) + "]";
}

/// The option's value must be a finite number within [lo, hi] (open at lo when lo_open).
inline CLI::Validator finite_in(double lo, double hi, bool lo_open = false) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(text.c_str(), &end);
        if (end == text.c_str() || *end != '\0') return "'" + text + "' is not a number";
        const bool in = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
        if (!in) return "'" + text + "' is not in " + interval_text(lo, hi, lo_open);
        return {};
      },
      interval_text(lo, hi, lo_open));
}

}  // namespace jetswarm::checks
