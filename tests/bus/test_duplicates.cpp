// Several brokers: the endpoint list and the (source, seq) key the subscriber drops copies by.
#include <doctest/doctest.h>

#include "jetswarm/bus/duplicates.hpp"

using namespace jetswarm::bus;

TEST_CASE("split_endpoints takes one endpoint or a comma-separated list, blanks trimmed") {
  CHECK(split_endpoints("tcp://127.0.0.1:5556") == std::vector<std::string>{"tcp://127.0.0.1:5556"});
  CHECK(split_endpoints("tcp://a:1, tcp://b:2 ,") == std::vector<std::string>{"tcp://a:1", "tcp://b:2"});
  CHECK(split_endpoints("").empty());
}

TEST_CASE("message_key: the same message has the same key, another seq or group another") {
  const auto key = [](const Message& m) { return message_key(topic_of(m), encode(m)); };
  RobotState s;
  s.id = 2;
  s.stamp_s = 10.5;
  REQUIRE(key(s));
  CHECK(key(s) == key(s));
  RobotState later = s;
  later.stamp_s = 10.6;
  CHECK(key(later)->seq != key(s)->seq);
  CHECK(key(later)->source == key(s)->source);
  RobotState other = s;
  other.id = 3;
  CHECK(key(other)->source != key(s)->source);

  // Group commands: one source per (topic, group): two operators' goals of the same seq for two groups are two.
  const GoalCmd a{7, 1.0, 1.0, 0.1, "a"};
  const GoalCmd b{7, 1.0, 1.0, 0.1, "b"};
  CHECK(key(a)->seq == 7);
  CHECK(key(a)->source != key(b)->source);
  CHECK_FALSE(key(EstopCmd{9, {0xE1}, {}}).has_value());  // never a copy: an e-stop word is merged every time
  FormationCmd f;
  f.seq = 5;
  f.preset = "column";
  f.spacing_m = 0.3;
  f.group = "g";
  CHECK(key(f)->seq == 5);
  CHECK(key(PathCmd{6, {{1.0, 1.0}}, 0.1, "g"})->seq == 6);
  CHECK(key(ParamsCmd{8, {{"tracking.k1", 1.0}}, "g"})->seq == 8);

  // Poses: frame_seq and capture stamp (two unsynchronised cameras may share a frame number).
  Poses p;
  p.frame_seq = 4;
  p.capture_time_s = 1.25;
  Poses q = p;
  q.capture_time_s = 1.26;
  CHECK(key(p) == key(p));
  CHECK(key(p)->seq != key(q)->seq);
  CHECK(key(Obstacles{3.0, {}}) != key(Obstacles{3.5, {}}));

  // Broker stats: one source per broker (2.2 broker_id), so two brokers' stats never drop each other.
  BrokerStats one;
  one.stamp_s = 12.0;
  one.broker_id = "pc1 tcp://0.0.0.0:5556";
  BrokerStats two = one;
  two.broker_id = "pc2 tcp://0.0.0.0:5556";
  CHECK(key(one) == key(one));
  CHECK(key(one)->seq == key(two)->seq);
  CHECK(key(one)->source != key(two)->source);
}

TEST_CASE("message_key reads a truncated or garbage payload without reading past it") {
  RobotState s;
  s.id = 1;
  s.stamp_s = 2.0;
  const Buffer full = encode(s);
  for (std::size_t n = 0; n < full.size(); ++n) (void)message_key("state/1/", Bytes(full.data(), n));
  Buffer junk(64, 0xff);
  CHECK_FALSE(message_key("state/1/", junk));
  CHECK_FALSE(message_key("no/such/topic", full));
}

TEST_CASE("DuplicateFilter: a copy within the window is dropped, a new seq or another source is not") {
  DuplicateFilter f;
  CHECK_FALSE(f.duplicate({1, 100}));
  CHECK(f.duplicate({1, 100}));
  CHECK_FALSE(f.duplicate({2, 100}));
  CHECK_FALSE(f.duplicate({1, 101}));
  // More sources than the table: none is refused, old ones are forgotten.
  for (std::uint64_t s = 10; s < 10 + 4 * DuplicateFilter::kSources; ++s) CHECK_FALSE(f.duplicate({s, 1}));
  CHECK(f.dropped() == 1);
}
