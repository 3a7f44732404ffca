// An MCAP writer (https://mcap.dev/spec, format version 0): schemas and channels as they appear,
// messages batched into uncompressed chunks, each followed by its message indexes, and on close()
// the summary (schemas, channels, chunk and metadata indexes, statistics), the summary offsets and
// the footer. Every finished chunk goes to the file at once, so a process that dies loses at most
// the open chunk: the file stays readable by a streaming reader (mcap::Reader, @mcap/core's
// McapStreamReader) up to its last complete chunk.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/result.hpp"

namespace jetswarm::mcap {

using Bytes = std::span<const std::uint8_t>;

struct WriterOptions {
  /// A chunk is written out once its records reach this many bytes...
  std::size_t chunk_size_bytes = 1u << 20;
  /// ...or once it spans this much log time (checked on write() and flush_due()).
  std::uint64_t chunk_duration_ns = 1'000'000'000;
  /// Header.profile ("" = none of MCAP's well-known profiles) and Header.library.
  std::string profile;
  std::string library = "jetswarm-mcap";
  /// fdatasync() after every chunk: survives a power cut too, at the cost of a disk flush per chunk.
  /// Without it a crashed process still loses nothing that was written (the kernel holds it).
  bool sync_each_chunk = false;
};

struct WriterStats {
  std::uint64_t messages = 0;
  std::uint64_t payload_bytes = 0;  // message data only
  std::uint64_t file_bytes = 0;     // everything written to the file so far (the open chunk is not)
  std::uint32_t chunks = 0;
  std::uint16_t schemas = 0;
  std::uint32_t channels = 0;
};

/// Writes one MCAP file. Not thread-safe. After any error the writer refuses further calls.
class Writer {
 public:
  /// Creates (or truncates) `path` and writes the magic and the Header record.
  static jetswarm::Result<std::unique_ptr<Writer>> create(const std::string& path, const WriterOptions& options = {});
  /// Calls close() if it was not called (and drops its error: call close() to see it).
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// Adds a Schema record (ids count from 1). `encoding` e.g. "flatbuffer"; `data` the schema itself.
  jetswarm::Result<std::uint16_t> add_schema(std::string_view name, std::string_view encoding, Bytes data);
  /// Adds a Channel record (ids count from 0). `schema_id` 0 = no schema.
  jetswarm::Result<std::uint16_t> add_channel(std::string_view topic, std::uint16_t schema_id,
                                              std::string_view message_encoding,
                                              const std::map<std::string, std::string>& metadata = {});
  /// Adds a Metadata record (name and key/value pairs), e.g. where and how a recording was made.
  jetswarm::Result<> add_metadata(std::string_view name, const std::map<std::string, std::string>& metadata);

  /// Appends a Message record to the open chunk; the sequence number counts per channel from 0.
  /// Times are nanoseconds since the Unix epoch by our convention (MCAP leaves the epoch to the user).
  jetswarm::Result<> write(std::uint16_t channel_id, std::uint64_t log_time_ns, std::uint64_t publish_time_ns,
                           Bytes data);

  /// Writes the open chunk out if its first message is chunk_duration_ns older than `now_ns`; call
  /// it periodically so that a quiet bus does not keep messages in memory only.
  jetswarm::Result<> flush_due(std::uint64_t now_ns);
  /// Writes the open chunk out now (if it holds anything).
  jetswarm::Result<> flush();
  /// Writes the open chunk, DataEnd, the summary, the summary offsets, the footer and the closing
  /// magic, then fsyncs and closes the file. Idempotent.
  jetswarm::Result<> close();

  const WriterStats& stats() const { return stats_; }
  const std::string& path() const { return path_; }

 private:
  struct Impl;
  Writer(std::string path, int fd, const WriterOptions& options);
  jetswarm::Result<> write_out(Bytes bytes, bool data_section);
  jetswarm::Result<> fail(const std::string& what);
  jetswarm::Result<> check_usable() const;

  std::string path_;
  int fd_ = -1;
  WriterOptions options_;
  WriterStats stats_;
  std::unique_ptr<Impl> impl_;
  std::string error_;
  bool closed_ = false;
};

}  // namespace jetswarm::mcap
