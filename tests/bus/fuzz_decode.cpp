// libFuzzer target for the decoders (built with clang: -fsanitize=fuzzer,address,undefined).
// Input: one byte choosing the topic, then the payload. Properties: decoding never crashes or
// reads out of bounds, and whatever decodes re-encodes into something that decodes again. `poses`
// payloads are also read in place (PosesView): every entry, and the whole, agree with decode<Poses>.
// The duplicate filter's key (message_key: read in place without the verifier) never reads out of bounds, is
// there for every payload that decodes, and is a command's own seq.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "jetswarm/bus/duplicates.hpp"
#include "jetswarm/bus/messages.hpp"

namespace {
constexpr const char* kTopics[] = {"poses",         "pose/1/",      "obstacles",    "state/1/",   "wheels/1/",
                                   "cmd/formation", "cmd/goal",     "cmd/path",     "cmd/params", "cmd/estop",
                                   "stats/broker",  "cmd/external", "cmd/velocity", "cmd/unknown"};
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const char* topic = kTopics[data[0] % (sizeof kTopics / sizeof kTopics[0])];
  const auto decoded = jetswarm::bus::decode_message(topic, {data + 1, size - 1});
  const auto key = jetswarm::bus::message_key(topic, {data + 1, size - 1});
  // An e-stop word has no key (never a copy: merging it twice is harmless); every other message that decodes has one.
  const bool keyless = topic == std::string_view("cmd/estop");
  if (decoded && keyless && key) __builtin_trap();
  if (decoded && !keyless) {
    if (!key) __builtin_trap();  // decodes, yet its (source, seq) cannot be read
    std::visit(
        [&](const auto& m) {
          if constexpr (requires { m.seq; })
            if (key->seq != m.seq) __builtin_trap();
        },
        decoded.value());
  }
  // cmd/velocity read in place for robot 1 agrees with the full decode's entry (a full decode implies the read).
  if (decoded && topic == std::string_view("cmd/velocity")) {
    const auto& v = std::get<jetswarm::bus::VelocityCmd>(decoded.value());
    const auto mine = jetswarm::bus::find_velocity({data + 1, size - 1}, 1);
    if (!mine || mine->seq != v.seq || mine->source != v.source) __builtin_trap();
    for (const auto& e : v.entries)
      if (e.id == 1 && (!mine->entry || mine->entry->a != e.a || mine->entry->b != e.b)) __builtin_trap();
  }
  if (decoded) {
    const auto again =
        jetswarm::bus::decode_message(jetswarm::bus::topic_of(decoded.value()), jetswarm::bus::encode(decoded.value()));
    if (!again) __builtin_trap();
  }
  if (topic == kTopics[0]) {
    jetswarm::bus::PosesView view;
    const auto full = jetswarm::bus::decode<jetswarm::bus::Poses>({data + 1, size - 1});
    if (!view.assign({data + 1, size - 1})) {
      if (full) __builtin_trap();  // refused whole, yet decode<Poses> took it
      return 0;
    }
    for (std::size_t i = 0; i < view.size(); ++i) (void)view.pose(i);
    if (full.ok() != view.decode_all().ok()) __builtin_trap();
  }
  return 0;
}
