// The 3.3 messages of a user's own controller (docs/PROTOCOL.md 4c): cmd/external and cmd/velocity on the wire.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "jetswarm/bus/duplicates.hpp"
#include "jetswarm/bus/messages.hpp"
#include "jetswarm/bus/topics.hpp"

using namespace jetswarm::bus;

namespace {

VelocityCmd sample_step() {
  return VelocityCmd{0xABCDEF, 41, 12.5, VelocityKind::unicycle, {{3, 0.25, -1.5}, {7, -0.1, 0.0}, {9, 0.0, 2.0}}};
}

template <class T>
DecodeError refusal(const T& m) {
  const Buffer b = encode(m);
  const auto d = decode<T>(b);
  REQUIRE(!d.ok());
  return d.error();
}

}  // namespace

TEST_CASE("cmd/external and cmd/velocity survive the wire, velocities as floats (within 1e-7 relative)") {
  const ExternalCmd x{9, "lab", {4, 2, 8}, 0.5, 0.1};
  const Buffer xb = encode(x);
  const auto xd = decode<ExternalCmd>(xb);
  REQUIRE(xd.ok());
  CHECK(xd->seq == 9);
  CHECK(xd->group == "lab");
  CHECK(xd->members == std::vector<std::uint16_t>{4, 2, 8});
  CHECK(xd->command_timeout_s == 0.5);
  CHECK(xd->si_offset_m == 0.1);

  const Buffer vb = encode(sample_step());
  const auto vd = decode<VelocityCmd>(vb);
  REQUIRE(vd.ok());
  CHECK(vd->source == 0xABCDEF);
  CHECK(vd->seq == 41);
  CHECK(vd->stamp_s == 12.5);
  REQUIRE(vd->entries.size() == 3);
  CHECK(vd->entries[0].id == 3);
  CHECK(vd->entries[0].a == doctest::Approx(0.25).epsilon(1e-7));
  CHECK(vd->entries[0].b == doctest::Approx(-1.5).epsilon(1e-7));
  CHECK(vd->entries[2].b == doctest::Approx(2.0).epsilon(1e-7));
  CHECK(vb.size() < 80 + 12 * 3);  // 12 bytes an entry, one header
}

TEST_CASE("find_velocity reads one robot's entry in place: the same as the full decode, or none") {
  const Buffer b = encode(sample_step());
  const auto mine = find_velocity(b, 7);
  REQUIRE(mine.ok());
  CHECK(mine->seq == 41);
  CHECK(mine->source == 0xABCDEF);
  REQUIRE(mine->entry.has_value());
  CHECK(mine->entry->a == doctest::Approx(-0.1).epsilon(1e-7));
  const auto none = find_velocity(b, 5);
  REQUIRE(none.ok());
  CHECK(!none->entry.has_value());
}

TEST_CASE("find_velocity refuses its own entry out of range, and not another robot's it never reads") {
  VelocityCmd v = sample_step();
  v.entries[1].a = 20.0;  // robot 7: 20 m/s
  const Buffer b = encode(v);
  const auto bad = find_velocity(b, 7);
  REQUIRE(!bad.ok());
  CHECK(bad.error().reason == RejectReason::out_of_range);
  CHECK(bad.error().field == "entries[1].a");
  CHECK(find_velocity(b, 3).ok());
  CHECK(refusal(v).field == "entries[1].a");  // the full decode refuses the whole step
}

TEST_CASE("cmd/velocity refusals name the field: NaN, source 0, a repeated id, an unknown kind") {
  VelocityCmd v = sample_step();
  v.entries[0].b = std::numeric_limits<double>::quiet_NaN();
  CHECK(refusal(v).reason == RejectReason::not_finite);
  v = sample_step();
  v.source = 0;
  CHECK(refusal(v).field == "source");
  v = sample_step();
  v.entries[2].id = 3;
  CHECK(refusal(v).field == "entries[2].id");
  v = sample_step();
  v.kind = static_cast<VelocityKind>(7);
  CHECK(refusal(v).field == "kind");
  v = sample_step();
  v.kind = VelocityKind::single_integrator;
  v.entries[2].b = 20.0;  // vy: a speed, at most 10 m/s (a unicycle's b is a turn rate, up to 100 rad/s)
  CHECK(refusal(v).field == "entries[2].b");
}

TEST_CASE("cmd/external refusals: no member, a repeated member, timeout and offset outside their bounds") {
  CHECK(refusal(ExternalCmd{1, "", {}, 0.3, 0.05}).field == "members");
  CHECK(refusal(ExternalCmd{1, "", {2, 2}, 0.3, 0.05}).field == "members[1]");
  CHECK(refusal(ExternalCmd{1, "", {2}, 0.01, 0.05}).field == "command_timeout_s");
  CHECK(refusal(ExternalCmd{1, "", {2}, 5.0, 0.05}).field == "command_timeout_s");
  CHECK(refusal(ExternalCmd{1, "", {2}, 0.3, 0.0}).field == "si_offset_m");
  CHECK(refusal(ExternalCmd{1, "bad group!", {2}, 0.3, 0.05}).field == "group");
}

TEST_CASE("cmd/external is latched per group, cmd/velocity never, both decode by topic") {
  CHECK(is_latched(kExternalTopic));
  CHECK(!is_latched(kVelocityTopic));
  const Buffer b = encode(sample_step());
  const auto m = decode_message(kVelocityTopic, b);
  REQUIRE(m.ok());
  CHECK(std::holds_alternative<VelocityCmd>(m.value()));
  CHECK(topic_of(m.value()) == kVelocityTopic);
  const ExternalCmd x{2, "g", {1}, 0.3, 0.05};
  CHECK(*command_group(Message(x)) == "g");
  CHECK(command_group(m.value()) == nullptr);
}

TEST_CASE("two brokers' copies of one step are one step, two sources' equal seqs are two") {
  const Buffer a = encode(sample_step());
  VelocityCmd other = sample_step();
  other.source = 0x1234;
  const Buffer b = encode(other);
  const auto ka = message_key(kVelocityTopic, a);
  const auto kb = message_key(kVelocityTopic, b);
  REQUIRE(ka.has_value());
  REQUIRE(kb.has_value());
  CHECK(*ka == *message_key(kVelocityTopic, a));
  CHECK(!(*ka == *kb));
}
