// A streaming MCAP reader: walks the data section from the start and hands out every message in
// file order, without needing the summary or footer. A file cut off by a crash (no summary, a
// partial last chunk) yields everything up to its last complete record; problem() then says
// where it ended. Chunks must be uncompressed (what mcap::Writer writes); a compressed or corrupt
// chunk is skipped and reported.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/result.hpp"

namespace jetswarm::mcap {

struct Schema {
  std::uint16_t id = 0;
  std::string name;      // e.g. "jetswarm.wire.Poses"
  std::string encoding;  // e.g. "flatbuffer"
  std::vector<std::uint8_t> data;
};

struct Channel {
  std::uint16_t id = 0;
  std::uint16_t schema_id = 0;  // 0 = no schema
  std::string topic;
  std::string message_encoding;
  std::map<std::string, std::string> metadata;
};

/// One message. `topic`, `channel` and `payload` point into the reader: valid until the next
/// call to next() (copy what you keep).
struct MessageView {
  std::string_view topic;
  std::uint64_t log_time_ns = 0;
  std::uint64_t publish_time_ns = 0;
  std::span<const std::uint8_t> payload;
  std::uint32_t sequence = 0;
  const Channel* channel = nullptr;
};

class Reader {
 public:
  /// Opens `path` and reads the magic and the Header record; fails for a file that is not MCAP.
  static jetswarm::Result<Reader> open(const std::string& path);

  /// The next message in file order, or nullopt at the end of the data (then see complete() and
  /// problem()).
  std::optional<MessageView> next();

  /// True once the Data End record was reached: the writer closed the file cleanly.
  bool complete() const { return complete_; }
  /// Empty, or what cut the read short or was skipped, e.g. "truncated: record at byte 5123 needs
  /// 1048620 bytes, 3077 left (the file ends early: the recorder stopped without closing it)".
  const std::string& problem() const { return problem_; }

  /// Schemas and channels seen so far (all of them once next() returned nullopt).
  const std::map<std::uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<std::uint16_t, Channel>& channels() const { return channels_; }
  /// Metadata records seen so far, by name.
  const std::map<std::string, std::map<std::string, std::string>>& metadata() const { return metadata_; }
  const std::string& profile() const { return profile_; }
  const std::string& library() const { return library_; }
  /// Complete chunks read so far.
  std::uint64_t chunks() const { return chunks_; }

 private:
  struct FileCloser {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  Reader() = default;
  bool read_record(std::uint8_t& op, std::vector<std::uint8_t>& content);
  std::optional<MessageView> handle(std::uint8_t op, std::span<const std::uint8_t> content, std::uint64_t at);
  void note(const std::string& problem);

  std::unique_ptr<std::FILE, FileCloser> file_;
  std::string path_;
  std::uint64_t size_ = 0;
  std::uint64_t offset_ = 0;
  std::vector<std::uint8_t> record_;
  std::vector<std::uint8_t> chunk_;
  std::size_t chunk_at_ = 0;
  std::uint64_t chunk_offset_ = 0;
  std::map<std::uint16_t, Schema> schemas_;
  std::map<std::uint16_t, Channel> channels_;
  std::map<std::string, std::map<std::string, std::string>> metadata_;
  std::string profile_, library_, problem_;
  std::uint64_t chunks_ = 0;
  bool complete_ = false;
  bool done_ = false;
};

}  // namespace jetswarm::mcap
