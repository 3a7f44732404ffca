// MCAP's serialisation (spec, "Serialization"): little-endian integers, uint32-length-prefixed
// strings, maps and arrays; every record is <opcode uint8><content length uint64><content>.
// Private to shared/mcap (the writer and the reader).
#pragma once

#include <cstdint>
#include <cstring>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace jetswarm::mcap::detail {

inline constexpr std::uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
inline constexpr std::size_t kRecordPrefix = 1 + 8;  // opcode + content length

enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

/// Appends MCAP-serialised fields to a byte vector.
class Out {
 public:
  explicit Out(std::vector<std::uint8_t>& buf) : buf_(buf) {}
  void u8(std::uint8_t v) { buf_.push_back(v); }
  void u16(std::uint16_t v) { le(v, 2); }
  void u32(std::uint32_t v) { le(v, 4); }
  void u64(std::uint64_t v) { le(v, 8); }
  void bytes(std::span<const std::uint8_t> b) { buf_.insert(buf_.end(), b.begin(), b.end()); }
  void str(std::string_view s) {
    u32(static_cast<std::uint32_t>(s.size()));
    bytes({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()});
  }
  void string_map(const std::map<std::string, std::string>& m) {
    const std::size_t at = begin_length();
    for (const auto& [k, v] : m) {
      str(k);
      str(v);
    }
    end_length(at);
  }
  /// Reserves a uint32 byte length at the current end; end_length() fills it in.
  std::size_t begin_length() {
    u32(0);
    return buf_.size();
  }
  void end_length(std::size_t at) {
    const auto n = static_cast<std::uint32_t>(buf_.size() - at);
    for (int i = 0; i < 4; ++i) buf_[at - 4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(n >> (8 * i));
  }
  /// Appends a record: the opcode, a uint64 content length and the content `fields()` appends here.
  template <class Fields>
  void record(std::uint8_t op, Fields&& fields) {
    u8(op);
    u64(0);
    const std::size_t at = buf_.size();
    fields();
    const std::uint64_t n = buf_.size() - at;
    for (int i = 0; i < 8; ++i) buf_[at - 8 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(n >> (8 * i));
  }
  std::size_t size() const { return buf_.size(); }

 private:
  void le(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) buf_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  std::vector<std::uint8_t>& buf_;
};

/// Reads MCAP-serialised fields from a byte span; every read is bounds-checked and a short read
/// sets ok() to false (and returns zeros) instead of reading past the end.
class In {
 public:
  explicit In(std::span<const std::uint8_t> b) : b_(b) {}
  bool ok() const { return ok_; }
  std::size_t left() const { return b_.size() - at_; }
  std::size_t position() const { return at_; }
  std::uint8_t u8() { return static_cast<std::uint8_t>(le(1)); }
  std::uint16_t u16() { return static_cast<std::uint16_t>(le(2)); }
  std::uint32_t u32() { return static_cast<std::uint32_t>(le(4)); }
  std::uint64_t u64() { return le(8); }
  std::span<const std::uint8_t> bytes(std::uint64_t n) {
    if (!ok_ || n > left()) {
      ok_ = false;
      return {};
    }
    const auto out = b_.subspan(at_, static_cast<std::size_t>(n));
    at_ += static_cast<std::size_t>(n);
    return out;
  }
  std::span<const std::uint8_t> rest() { return bytes(left()); }
  std::string str() {
    const auto b = bytes(u32());
    return {reinterpret_cast<const char*>(b.data()), b.size()};
  }
  std::map<std::string, std::string> string_map() {
    In m(bytes(u32()));
    std::map<std::string, std::string> out;
    while (ok_ && m.ok() && m.left() > 0) {
      std::string k = m.str();
      std::string v = m.str();
      if (m.ok()) out.emplace(std::move(k), std::move(v));
    }
    ok_ = ok_ && m.ok();
    return out;
  }

 private:
  std::uint64_t le(int n) {
    if (!ok_ || left() < static_cast<std::size_t>(n)) {
      ok_ = false;
      return 0;
    }
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(b_[at_ + static_cast<std::size_t>(i)]) << (8 * i);
    at_ += static_cast<std::size_t>(n);
    return v;
  }
  std::span<const std::uint8_t> b_;
  std::size_t at_ = 0;
  bool ok_ = true;
};

}  // namespace jetswarm::mcap::detail
