// The last-value cache on disk: a LatchedState FlatBuffer (schema: shared/bus/schema/jetswarm.fbs). Its
// entries are in arrival order, oldest first, with one entry per (topic, group) of the group commands;
// a file written before groups were latched (one entry per topic, sorted by topic) reads the same way.
#include <fcntl.h>
#include <flatbuffers/flatbuffers.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "jetswarm/broker/broker.hpp"
#include "jetswarm_generated.h"

namespace jetswarm::broker {

namespace w = jetswarm::wire;
using jetswarm::Result;

Result<LatchedEntries> load_latched(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return Result<LatchedEntries>::failure(path +
                                           ": is a directory; --state names the file to keep the latched messages in");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (errno == ENOENT) return LatchedEntries{};
    return Result<LatchedEntries>::failure(path + ": cannot read the state file: " + std::strerror(errno));
  }
  std::string bytes;
  try {
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  } catch (const std::exception& e) {  // libstdc++'s filebuf throws on a read error (EISDIR, EIO)
    return Result<LatchedEntries>::failure(path + ": cannot read the state file: " + e.what());
  }
  const std::vector<std::uint64_t> aligned((bytes.size() + 7) / 8 + 1);
  std::memcpy(const_cast<std::uint64_t*>(aligned.data()), bytes.data(), bytes.size());
  const auto* data = reinterpret_cast<const std::uint8_t*>(aligned.data());
  flatbuffers::Verifier verifier(data, bytes.size());
  if (bytes.size() < 8 || !verifier.VerifyBuffer<w::LatchedState>(nullptr))
    return Result<LatchedEntries>::failure(path + ": not a swarm-broker state file, or truncated", kMalformedStateFile);
  const auto* state = flatbuffers::GetRoot<w::LatchedState>(data);
  // A 1.x or 2.x broker's file still loads: 3.0 decodes their entries (1.x: the default group's; a 2.x e-stop
  // release is dropped at load: it names no engage).
  if (const auto major = state->protocol()->major_version();
      major < bus::kOldestReadableMajor || major > bus::kProtocolMajor)
    return Result<LatchedEntries>::failure(
        path + ": written by protocol major version " + std::to_string(state->protocol()->major_version()),
        kMalformedStateFile);
  LatchedEntries latched;
  if (state->entries()) {
    latched.reserve(state->entries()->size());
    for (const auto* e : *state->entries())
      latched.push_back({e->topic()->str(), bus::Buffer(e->payload()->begin(), e->payload()->end())});
  }
  return latched;
}

const LatchedEntry* find_latched(const LatchedEntries& entries, std::string_view topic) {
  for (auto it = entries.rbegin(); it != entries.rend(); ++it)
    if (it->topic == topic) return &*it;
  return nullptr;
}

Result<> save_latched(const std::string& path, const LatchedEntries& latched) {
  flatbuffers::FlatBufferBuilder fbb(1024);
  std::vector<flatbuffers::Offset<w::LatchedEntry>> entries;
  for (const auto& [topic, payload] : latched)
    entries.push_back(w::CreateLatchedEntry(fbb, fbb.CreateString(topic), fbb.CreateVector(payload)));
  const w::ProtocolVersion version(bus::kProtocolMajor, bus::kProtocolMinor);
  fbb.Finish(w::CreateLatchedState(fbb, &version, fbb.CreateVector(entries)));

  // Same directory, so rename() is atomic: a crash leaves either the old or the new file.
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Result<>::failure(tmp + ": " + std::strerror(errno));
  const auto* p = fbb.GetBufferPointer();
  std::size_t left = fbb.GetSize();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string err = std::strerror(errno);
      ::close(fd);
      return Result<>::failure(tmp + ": " + err);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) return Result<>::failure(tmp + ": " + std::strerror(errno));
  if (::rename(tmp.c_str(), path.c_str()) != 0) return Result<>::failure(path + ": rename: " + std::strerror(errno));
  return {};
}

}  // namespace jetswarm::broker
