#include "jetswarm/mcap/reader.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>

#include "encoding.hpp"
#include "jetswarm/mcap/crc32.hpp"

namespace jetswarm::mcap {

using jetswarm::Result;
using namespace detail;

Result<Reader> Reader::open(const std::string& path) {
  Reader r;
  r.path_ = path;
  r.file_.reset(std::fopen(path.c_str(), "rbe"));
  if (!r.file_) return Result<Reader>::failure("cannot open " + path + ": " + std::strerror(errno));
  struct stat st {};
  if (fstat(fileno(r.file_.get()), &st) != 0)
    return Result<Reader>::failure("cannot stat " + path + ": " + std::strerror(errno));
  r.size_ = static_cast<std::uint64_t>(st.st_size);

  std::uint8_t magic[sizeof kMagic];
  if (std::fread(magic, 1, sizeof magic, r.file_.get()) != sizeof magic ||
      std::memcmp(magic, kMagic, sizeof magic) != 0)
    return Result<Reader>::failure(path + ": not an MCAP file (no MCAP0 magic at the start)");
  r.offset_ = sizeof magic;
  std::uint8_t op = 0;
  std::vector<std::uint8_t> content;
  if (!r.read_record(op, content) || op != kHeader)
    return Result<Reader>::failure(path + ": no Header record after the magic");
  In in(content);
  r.profile_ = in.str();
  r.library_ = in.str();
  if (!in.ok()) return Result<Reader>::failure(path + ": malformed Header record");
  return r;
}

void Reader::note(const std::string& problem) {
  if (!problem_.empty()) problem_ += "; ";
  problem_ += problem;
}

bool Reader::read_record(std::uint8_t& op, std::vector<std::uint8_t>& content) {
  const std::uint64_t at = offset_;
  const std::uint64_t left = size_ - offset_;
  if (left == 0) {
    note("truncated: the file ends at byte " + std::to_string(at) +
         " without a Data End record (the writer did not close it)");
    return false;
  }
  std::uint8_t prefix[kRecordPrefix];
  if (left < kRecordPrefix || std::fread(prefix, 1, kRecordPrefix, file_.get()) != kRecordPrefix) {
    note("truncated: partial record header at byte " + std::to_string(at));
    return false;
  }
  In in({prefix, kRecordPrefix});
  op = in.u8();
  const std::uint64_t length = in.u64();
  if (length > left - kRecordPrefix) {
    note("truncated: record (opcode " + std::to_string(op) + ") at byte " + std::to_string(at) + " needs " +
         std::to_string(length) + " bytes, " + std::to_string(left - kRecordPrefix) + " left");
    return false;
  }
  content.resize(static_cast<std::size_t>(length));
  if (std::fread(content.data(), 1, content.size(), file_.get()) != content.size()) {
    note("read error at byte " + std::to_string(at) + ": " + std::strerror(errno));
    return false;
  }
  offset_ += kRecordPrefix + length;
  return true;
}

std::optional<MessageView> Reader::handle(std::uint8_t op, std::span<const std::uint8_t> content, std::uint64_t at) {
  In in(content);
  switch (op) {
    case kSchema: {
      Schema s;
      s.id = in.u16();
      s.name = in.str();
      s.encoding = in.str();
      const auto data = in.bytes(in.u32());
      s.data.assign(data.begin(), data.end());
      if (!in.ok()) {
        note("malformed Schema record at byte " + std::to_string(at));
      } else if (s.id != 0) {  // spec: a schema id of 0 is invalid and ignored
        schemas_.insert_or_assign(s.id, std::move(s));
      }
      return std::nullopt;
    }
    case kChannel: {
      Channel c;
      c.id = in.u16();
      c.schema_id = in.u16();
      c.topic = in.str();
      c.message_encoding = in.str();
      c.metadata = in.string_map();
      if (!in.ok())
        note("malformed Channel record at byte " + std::to_string(at));
      else
        channels_.insert_or_assign(c.id, std::move(c));
      return std::nullopt;
    }
    case kMessage: {
      MessageView m;
      const std::uint16_t channel = in.u16();
      m.sequence = in.u32();
      m.log_time_ns = in.u64();
      m.publish_time_ns = in.u64();
      m.payload = in.rest();
      const auto it = channels_.find(channel);
      if (!in.ok() || it == channels_.end()) {
        note(std::string(in.ok() ? "message before its channel " + std::to_string(channel) : "malformed message") +
             " at byte " + std::to_string(at));
        return std::nullopt;
      }
      m.channel = &it->second;
      m.topic = it->second.topic;
      return m;
    }
    case kMetadata: {
      std::string name = in.str();
      auto values = in.string_map();
      if (in.ok()) metadata_.insert_or_assign(std::move(name), std::move(values));
      return std::nullopt;
    }
    default:  // indexes, attachments, anything newer: not needed to stream messages
      return std::nullopt;
  }
}

std::optional<MessageView> Reader::next() {
  for (;;) {
    // Inside a chunk: its records, one by one.
    while (chunk_at_ < chunk_.size()) {
      In in(std::span<const std::uint8_t>(chunk_).subspan(chunk_at_));
      const std::uint8_t op = in.u8();
      const std::uint64_t length = in.u64();
      if (!in.ok() || length > in.left()) {
        note("malformed chunk at byte " + std::to_string(chunk_offset_) + ": record overruns it");
        chunk_at_ = chunk_.size();
        break;
      }
      const auto content = in.bytes(length);
      const std::uint64_t at = chunk_offset_;
      chunk_at_ += kRecordPrefix + static_cast<std::size_t>(length);
      if (auto m = handle(op, content, at)) return m;
    }
    if (done_) return std::nullopt;

    const std::uint64_t at = offset_;
    std::uint8_t op = 0;
    if (!read_record(op, record_)) {
      done_ = true;
      return std::nullopt;
    }
    if (op == kDataEnd || op == kFooter) {
      complete_ = op == kDataEnd;
      if (op == kFooter) note("footer without a Data End record at byte " + std::to_string(at));
      done_ = true;
      return std::nullopt;
    }
    if (op != kChunk) {
      if (auto m = handle(op, record_, at)) return m;
      continue;
    }

    In in(record_);
    in.u64();  // message_start_time
    in.u64();  // message_end_time
    const std::uint64_t uncompressed_size = in.u64();
    const std::uint32_t crc = in.u32();
    const std::string compression = in.str();
    const auto records = in.bytes(in.u64());
    if (!in.ok()) {
      note("malformed chunk at byte " + std::to_string(at));
      continue;
    }
    if (!compression.empty()) {
      note("chunk at byte " + std::to_string(at) + " skipped: compression '" + compression + "' not supported");
      continue;
    }
    if (records.size() != uncompressed_size) {
      note("chunk at byte " + std::to_string(at) + " skipped: size mismatch");
      continue;
    }
    if (crc != 0 && crc32(records) != crc) {
      note("chunk at byte " + std::to_string(at) + " skipped: CRC mismatch");
      continue;
    }
    chunk_.assign(records.begin(), records.end());
    chunk_at_ = 0;
    chunk_offset_ = at;
    ++chunks_;
  }
}

}  // namespace jetswarm::mcap
