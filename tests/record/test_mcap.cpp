// jetswarm::mcap writer and reader, and the recorder's topic -> channel/schema mapping.
#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN
#include <doctest/doctest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm/mcap/crc32.hpp"
#include "jetswarm/mcap/reader.hpp"
#include "jetswarm/mcap/writer.hpp"
#include "jetswarm/record/recorder.hpp"

namespace fs = std::filesystem;
using namespace jetswarm;

namespace {

// A file under the system temp dir, removed at the end of the test case.
struct TempFile {
  fs::path path;
  explicit TempFile(const std::string& name)
      : path(fs::temp_directory_path() / ("jetswarm-mcap-" + std::to_string(getpid()) + "-" + name)) {}
  ~TempFile() {
    std::error_code ec;
    fs::remove(path, ec);
  }
  std::string str() const { return path.string(); }
};

std::vector<std::uint8_t> read_bytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}
void write_bytes(const fs::path& p, const std::vector<std::uint8_t>& bytes) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}
std::uint64_t le64(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(b[at + i]) << (8 * i);
  return v;
}

std::vector<std::uint8_t> payload_of(std::size_t i) {
  std::vector<std::uint8_t> p(10 + i % 7);
  for (std::size_t k = 0; k < p.size(); ++k) p[k] = static_cast<std::uint8_t>(i * 31 + k);
  return p;
}

struct Read {
  std::string topic;
  std::uint64_t log_time_ns;
  std::vector<std::uint8_t> payload;
  std::uint32_t sequence;
};

std::vector<Read> read_all(mcap::Reader& r) {
  std::vector<Read> out;
  while (auto m = r.next())
    out.push_back({std::string(m->topic), m->log_time_ns, {m->payload.begin(), m->payload.end()}, m->sequence});
  return out;
}

// Writes `n` messages alternating over two channels, 1 ms apart, with small chunks.
void write_sample(const std::string& path, std::size_t n, std::size_t chunk_bytes, bool close = true) {
  mcap::WriterOptions o;
  o.chunk_size_bytes = chunk_bytes;
  auto w = mcap::Writer::create(path, o);
  REQUIRE(w);
  const std::uint8_t schema_data[] = {1, 2, 3, 4};
  const auto s = w.value()->add_schema("test.A", "flatbuffer", schema_data);
  REQUIRE(s);
  const auto a = w.value()->add_channel("a", s.value(), "flatbuffer", {{"k", "v"}});
  const auto b = w.value()->add_channel("b/1/", 0, "");
  REQUIRE(a);
  REQUIRE(b);
  for (std::size_t i = 0; i < n; ++i) {
    const auto p = payload_of(i);
    REQUIRE(w.value()->write(i % 2 ? b.value() : a.value(), 1'000'000'000u + i * 1'000'000u, 5, p));
  }
  if (close) REQUIRE(w.value()->close());
}

}  // namespace

TEST_CASE("crc32: the standard check value and incremental updates agree") {
  const std::string s = "123456789";
  const auto bytes = bus::as_bytes(s);
  CHECK(mcap::crc32(bytes) == 0xCBF43926u);
  mcap::Crc32 c;
  c.update(bytes.subspan(0, 3));
  c.update(bytes.subspan(3, 1));
  c.update(bytes.subspan(4));
  CHECK(c.value() == 0xCBF43926u);
  CHECK(mcap::crc32({}) == 0u);
}

TEST_CASE("round trip: every message comes back in order with its topic, time, sequence and payload") {
  TempFile f("roundtrip.mcap");
  write_sample(f.str(), 500, 1 << 20);
  auto r = mcap::Reader::open(f.str());
  REQUIRE(r);
  const auto got = read_all(r.value());
  REQUIRE(got.size() == 500);
  for (std::size_t i = 0; i < got.size(); ++i) {
    CHECK(got[i].topic == (i % 2 ? "b/1/" : "a"));
    CHECK(got[i].log_time_ns == 1'000'000'000u + i * 1'000'000u);
    CHECK(got[i].sequence == i / 2);  // counted per channel
    CHECK(got[i].payload == payload_of(i));
  }
  CHECK(r.value().complete());
  CHECK(r.value().problem().empty());
  REQUIRE(r.value().schemas().size() == 1);
  CHECK(r.value().schemas().at(1).name == "test.A");
  CHECK(r.value().schemas().at(1).data == std::vector<std::uint8_t>{1, 2, 3, 4});
  REQUIRE(r.value().channels().size() == 2);
  CHECK(r.value().channels().at(0).metadata.at("k") == "v");
  CHECK(r.value().channels().at(1).schema_id == 0);
  CHECK(r.value().chunks() == 1);
}

TEST_CASE("file layout: magic at both ends, the footer points at the summary") {
  TempFile f("layout.mcap");
  write_sample(f.str(), 10, 1 << 20);
  const auto b = read_bytes(f.path);
  const std::vector<std::uint8_t> magic = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
  REQUIRE(b.size() > 2 * magic.size() + 29);
  CHECK(std::equal(magic.begin(), magic.end(), b.begin()));
  CHECK(std::equal(magic.begin(), magic.end(), b.end() - 8));
  const std::size_t footer = b.size() - 8 - 29;  // opcode, length, 8 + 8 + 4
  CHECK(b[footer] == 0x02);
  CHECK(le64(b, footer + 1) == 20);
  const auto summary_start = le64(b, footer + 9);
  const auto summary_offset_start = le64(b, footer + 17);
  REQUIRE(summary_start < summary_offset_start);
  REQUIRE(summary_offset_start < footer);
  CHECK(b[summary_start - 13] == 0x0F);  // Data End (1 + 8 + 4) right before the summary
  CHECK(b[summary_start] == 0x03);       // the schema group comes first
  CHECK(b[summary_offset_start] == 0x0E);
  // Summary CRC: from summary_start through summary_offset_start in the footer.
  std::uint32_t crc = 0;
  for (int i = 0; i < 4; ++i)
    crc |= static_cast<std::uint32_t>(b[footer + 25 + static_cast<std::size_t>(i)]) << (8 * i);
  CHECK(mcap::crc32(std::span(b).subspan(summary_start, footer + 25 - summary_start)) == crc);
}

TEST_CASE("chunks: a chunk is written when it reaches chunk_size_bytes") {
  TempFile f("chunks.mcap");
  // Each message record is 9 + 22 + 10..16 bytes, so a 1000-byte chunk holds about 20.
  write_sample(f.str(), 400, 1000);
  auto r = mcap::Reader::open(f.str());
  REQUIRE(r);
  CHECK(read_all(r.value()).size() == 400);
  CHECK(r.value().chunks() >= 15);
  CHECK(r.value().chunks() <= 25);
}

TEST_CASE("chunks: a chunk is closed when it spans chunk_duration_ns, or on flush_due once it is that old") {
  TempFile f("duration.mcap");
  mcap::WriterOptions o;
  o.chunk_duration_ns = 1'000'000'000;
  auto w = mcap::Writer::create(f.str(), o);
  REQUIRE(w);
  auto& writer = *w.value();
  const auto c = writer.add_channel("t", 0, "");
  REQUIRE(c);
  const std::uint8_t p[] = {7};
  // 0.0 s, 0.5 s: one chunk; 1.2 s opens a second; flush_due at 2.1 s is too early, at 2.2 s not.
  REQUIRE(writer.write(c.value(), 10'000'000'000u, 0, p));
  REQUIRE(writer.write(c.value(), 10'500'000'000u, 0, p));
  CHECK(writer.stats().chunks == 0);
  REQUIRE(writer.write(c.value(), 11'200'000'000u, 0, p));
  CHECK(writer.stats().chunks == 1);
  REQUIRE(writer.flush_due(12'100'000'000u));
  CHECK(writer.stats().chunks == 1);
  REQUIRE(writer.flush_due(12'200'000'000u));
  CHECK(writer.stats().chunks == 2);
  REQUIRE(writer.close());
  CHECK(writer.stats().messages == 3);
}

TEST_CASE("crash: a file without summary or footer is readable up to its last flushed chunk") {
  TempFile f("crash.mcap");
  TempFile copy("crash-copy.mcap");
  {
    mcap::WriterOptions o;
    o.chunk_size_bytes = 1000;
    auto w = mcap::Writer::create(f.str(), o);
    REQUIRE(w);
    const auto c = w.value()->add_channel("t", 0, "");
    REQUIRE(c);
    for (std::size_t i = 0; i < 100; ++i) REQUIRE(w.value()->write(c.value(), i, i, payload_of(i)));
    REQUIRE(w.value()->flush());
    for (std::size_t i = 100; i < 110; ++i) REQUIRE(w.value()->write(c.value(), i, i, payload_of(i)));
    // What a killed recorder leaves: everything flushed, the open chunk (10 messages) lost.
    fs::copy_file(f.path, copy.path, fs::copy_options::overwrite_existing);
  }
  auto r = mcap::Reader::open(copy.str());
  REQUIRE(r);
  const auto got = read_all(r.value());
  REQUIRE(got.size() == 100);
  CHECK(got.back().payload == payload_of(99));
  CHECK_FALSE(r.value().complete());
  CHECK(r.value().problem().find("truncated") != std::string::npos);
}

TEST_CASE("truncation: cut anywhere inside the last chunk, every earlier chunk is still read") {
  TempFile f("full.mcap");
  TempFile cut("cut.mcap");
  write_sample(f.str(), 300, 2000);
  const auto full = read_bytes(f.path);
  // Count the messages of every chunk but the last by reading a copy cut right before it.
  auto whole = mcap::Reader::open(f.str());
  REQUIRE(whole);
  const auto all = read_all(whole.value());
  const auto chunks = whole.value().chunks();
  REQUIRE(chunks >= 3);

  // Locate the last chunk record by walking the top-level records.
  std::size_t at = 8, last_chunk = 0, last_chunk_end = 0;
  while (at + 9 <= full.size()) {
    const auto op = full[at];
    const auto len = le64(full, at + 1);
    if (op == 0x06) {
      last_chunk = at;
      last_chunk_end = at + 9 + len;
    }
    if (op == 0x0F) break;
    at += 9 + len;
  }
  REQUIRE(last_chunk > 0);
  std::size_t before_last = 0;
  {
    write_bytes(cut.path, {full.begin(), full.begin() + static_cast<std::ptrdiff_t>(last_chunk)});
    auto r = mcap::Reader::open(cut.str());
    REQUIRE(r);
    before_last = read_all(r.value()).size();
    CHECK(r.value().chunks() == chunks - 1);
  }
  REQUIRE(before_last > 0);
  REQUIRE(before_last < all.size());
  for (std::size_t end :
       {last_chunk + 1, last_chunk + 9, last_chunk + 40, (last_chunk + last_chunk_end) / 2, last_chunk_end - 1}) {
    CAPTURE(end);
    write_bytes(cut.path, {full.begin(), full.begin() + static_cast<std::ptrdiff_t>(end)});
    auto r = mcap::Reader::open(cut.str());
    REQUIRE(r);
    const auto got = read_all(r.value());
    CHECK(got.size() == before_last);
    CHECK_FALSE(r.value().complete());
    CHECK(r.value().problem().find("truncated") != std::string::npos);
    for (std::size_t i = 0; i < got.size(); ++i) CHECK(got[i].payload == all[i].payload);
  }
}

TEST_CASE("corruption: a chunk whose CRC does not match is skipped and reported, the others are read") {
  TempFile f("corrupt.mcap");
  write_sample(f.str(), 300, 2000);
  auto bytes = read_bytes(f.path);
  // The first chunk follows the magic, the header and the schema/channel records; flip a byte
  // deep inside its records (past the 9 + 40 bytes of chunk header).
  std::size_t at = 8;
  while (bytes[at] != 0x06) at += 9 + le64(bytes, at + 1);
  bytes[at + 9 + 40 + 100] ^= 0xFF;
  write_bytes(f.path, bytes);
  auto r = mcap::Reader::open(f.str());
  REQUIRE(r);
  const auto got = read_all(r.value());
  CHECK(got.size() > 200);
  CHECK(got.size() < 300);
  CHECK(r.value().problem().find("CRC mismatch") != std::string::npos);
  CHECK(r.value().complete());
}

TEST_CASE("errors: unwritable path, not-MCAP input, use after close") {
  CHECK_FALSE(mcap::Writer::create("/nonexistent-dir/x.mcap"));
  CHECK(mcap::Writer::create("/nonexistent-dir/x.mcap").error().message.find("/nonexistent-dir/x.mcap") !=
        std::string::npos);
  TempFile f("notmcap.mcap");
  write_bytes(f.path, {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'});
  const auto r = mcap::Reader::open(f.str());
  REQUIRE_FALSE(r);
  CHECK(r.error().message.find("not an MCAP file") != std::string::npos);
  CHECK_FALSE(mcap::Reader::open("/nonexistent-dir/x.mcap"));

  TempFile g("closed.mcap");
  auto w = mcap::Writer::create(g.str());
  REQUIRE(w);
  REQUIRE(w.value()->close());
  CHECK(w.value()->close());  // idempotent
  const std::uint8_t p[] = {1};
  CHECK_FALSE(w.value()->write(0, 0, 0, p));
  CHECK_FALSE(w.value()->add_channel("t", 3, ""));  // and no such schema anyway
}

TEST_CASE("empty recording: a closed file with no messages is valid and complete") {
  TempFile f("empty.mcap");
  {
    auto w = mcap::Writer::create(f.str());
    REQUIRE(w);
    REQUIRE(w.value()->close());
  }
  auto r = mcap::Reader::open(f.str());
  REQUIRE(r);
  CHECK_FALSE(r.value().next());
  CHECK(r.value().complete());
  CHECK(r.value().problem().empty());
}

TEST_CASE("recorder: topics of docs/PROTOCOL.md and sim/truth map to their root tables, others to no schema") {
  CHECK(record::schema_name_for("poses") == "jetswarm.wire.Poses");
  CHECK(record::schema_name_for("pose/3/") == "jetswarm.wire.SinglePose");
  CHECK(record::schema_name_for("obstacles") == "jetswarm.wire.Obstacles");
  CHECK(record::schema_name_for("state/12/") == "jetswarm.wire.State");
  CHECK(record::schema_name_for("wheels/2/") == "jetswarm.wire.Wheels");
  CHECK(record::schema_name_for("cmd/formation") == "jetswarm.wire.FormationCmd");
  CHECK(record::schema_name_for("cmd/goal") == "jetswarm.wire.GoalCmd");
  CHECK(record::schema_name_for("cmd/path") == "jetswarm.wire.PathCmd");
  CHECK(record::schema_name_for("cmd/params") == "jetswarm.wire.ParamsCmd");
  CHECK(record::schema_name_for("cmd/estop") == "jetswarm.wire.EstopCmd");
  CHECK(record::schema_name_for("stats/broker") == "jetswarm.wire.BrokerStats");
  CHECK(record::schema_name_for("cmd/external") == "jetswarm.wire.ExternalCmd");
  CHECK(record::schema_name_for("cmd/velocity") == "jetswarm.wire.VelocityCmd");
  CHECK(record::schema_name_for("sim/truth") == "jetswarm.wire.Poses");  // Foxglove decodes it (issue 34 item 5)
  CHECK(record::schema_name_for("state/01/").empty());
  CHECK(record::schema_name_for("test/other").empty());
}

TEST_CASE("recorder: the embedded schema is a FlatBuffers binary schema naming our tables") {
  const auto s = record::binary_schema();
  REQUIRE(s.size() > 1000);
  CHECK(std::string(reinterpret_cast<const char*>(s.data()) + 4, 4) == "BFBS");  // file identifier
  const std::string text(reinterpret_cast<const char*>(s.data()), s.size());
  for (const char* name : {"jetswarm.wire.Poses", "jetswarm.wire.State", "jetswarm.wire.BrokerStats"})
    CHECK(text.find(name) != std::string::npos);
}

TEST_CASE("recorder: one channel per topic, one schema per root table, unknown topics without a schema") {
  TempFile f("recorder.mcap");
  std::vector<std::string> announced;
  {
    auto w = mcap::Writer::create(f.str());
    REQUIRE(w);
    record::Recorder rec(*w.value());
    rec.on_new_channel = [&](std::string_view topic, std::string_view) { announced.emplace_back(topic); };
    const std::uint8_t p[] = {1, 2, 3};
    for (const char* topic : {"state/1/", "state/2/", "state/1/", "poses", "future/topic", "poses"})
      REQUIRE(rec.record(topic, p, 42));
    CHECK(rec.channels() == 4);
    REQUIRE(w.value()->close());
  }
  CHECK(announced == std::vector<std::string>{"state/1/", "state/2/", "poses", "future/topic"});
  auto r = mcap::Reader::open(f.str());
  REQUIRE(r);
  const auto got = read_all(r.value());
  REQUIRE(got.size() == 6);
  CHECK(got[0].log_time_ns == 42);
  const auto& schemas = r.value().schemas();
  REQUIRE(schemas.size() == 2);  // State and Poses
  for (const auto& [id, s] : schemas) {
    CHECK(s.encoding == "flatbuffer");
    CHECK(s.data.size() == record::binary_schema().size());
  }
  for (const auto& [id, c] : r.value().channels()) {
    CAPTURE(c.topic);
    if (c.topic == "future/topic") {
      CHECK(c.schema_id == 0);
      CHECK(c.message_encoding.empty());
    } else {
      REQUIRE(schemas.count(c.schema_id) == 1);
      CHECK(schemas.at(c.schema_id).name == record::schema_name_for(c.topic));
      CHECK(c.message_encoding == "flatbuffer");
    }
  }
}
