// Writes one valid example of every payload into DIR, as seeds for fuzz_decode (first byte = the
// topic index fuzz_decode.cpp uses).
#include <fstream>
#include <iostream>
#include <string>

#include "jetswarm/bus/messages.hpp"

using namespace jetswarm::bus;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: bus_fuzz_seeds DIR\n";
    return 2;
  }
  RobotState state;
  state.id = 1;
  state.last_error = "none";
  state.battery_v = 12.0;
  const Message seeds[] = {
      Poses{1, 1.0, {{1, 0.5, 0.5, 0.1, 0.9, false}, {2, 1, 1, 1, 1, true}}},
      SinglePose{1, 1.0, {1, 0.5, 0.5, 0.1, 0.9, false}},
      Obstacles{1.0, {{1, 1, 0.2}}},
      state,
      Wheels{1, 1.0, 0.1, 0.2},
      FormationCmd{1, 1, "", 0, {{2, FormationLaw::l_l, {1, 3}, {0.3, 0.3}, 0.0, BearingFrame::world, -1}}},
      GoalCmd{1, 1, 1, 0.1},
      PathCmd{1, {{0, 0}, {1, 1}}, 0.1},
      ParamsCmd{1, {{"a.b", 1.0}}},
      EstopCmd{1, {0xE1}, {}},
      BrokerStats{1, 1, 1, 1, {{"poses", 1, 1, 1, 1}}},
      ExternalCmd{1, "g", {1, 2}, 0.3, 0.05},
      VelocityCmd{7, 1, 1.0, VelocityKind::unicycle, {{1, 0.1, 0.2}, {2, -0.1, 0.0}}},
  };
  int i = 0;
  for (const auto& m : seeds) {
    const auto payload = encode(m);
    std::ofstream out(std::string(argv[1]) + "/seed-" + std::to_string(i), std::ios::binary);
    out.put(static_cast<char>(i));
    out.write(reinterpret_cast<const char*>(payload.data()), static_cast<std::streamsize>(payload.size()));
    ++i;
  }
  return 0;
}
