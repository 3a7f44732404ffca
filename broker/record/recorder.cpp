#include "jetswarm/record/recorder.hpp"

#include <unistd.h>

#include <cerrno>
#include <ctime>
#include <zmq.hpp>

#include "jetswarm/bus/client.hpp"
#include "jetswarm/bus/messages.hpp"
#include "jetswarm/bus/topics.hpp"
#include "jetswarm/foxglove/mcap_sink.hpp"

namespace jetswarm::record {

using jetswarm::Result;

std::string_view schema_name_for(std::string_view topic) {
  if (topic == bus::kSimTruthTopic) return "jetswarm.wire.Poses";  // the simulator's truth: a Poses payload
  const auto parsed = bus::parse_topic(topic);
  if (!parsed) return {};
  switch (parsed->kind) {
    case bus::TopicKind::poses: return "jetswarm.wire.Poses";
    case bus::TopicKind::pose: return "jetswarm.wire.SinglePose";
    case bus::TopicKind::obstacles: return "jetswarm.wire.Obstacles";
    case bus::TopicKind::state: return "jetswarm.wire.State";
    case bus::TopicKind::wheels: return "jetswarm.wire.Wheels";
    case bus::TopicKind::formation: return "jetswarm.wire.FormationCmd";
    case bus::TopicKind::goal: return "jetswarm.wire.GoalCmd";
    case bus::TopicKind::path: return "jetswarm.wire.PathCmd";
    case bus::TopicKind::params: return "jetswarm.wire.ParamsCmd";
    case bus::TopicKind::estop: return "jetswarm.wire.EstopCmd";
    case bus::TopicKind::broker_stats: return "jetswarm.wire.BrokerStats";
    case bus::TopicKind::external: return "jetswarm.wire.ExternalCmd";
    case bus::TopicKind::velocity: return "jetswarm.wire.VelocityCmd";
  }
  return {};
}

Result<> Recorder::record(std::string_view topic, mcap::Bytes payload, std::uint64_t receive_time_ns) {
  auto channel = channels_.find(topic);
  if (channel == channels_.end()) {
    const std::string_view schema = schema_name_for(topic);
    std::uint16_t schema_id = 0;
    if (!schema.empty()) {
      auto s = schemas_.find(schema);
      if (s == schemas_.end()) {
        const auto id = writer_.add_schema(schema, "flatbuffer", binary_schema());
        if (!id) return Result<>::failure(id.error());
        s = schemas_.emplace(std::string(schema), id.value()).first;
      }
      schema_id = s->second;
    }
    const auto id = writer_.add_channel(topic, schema_id, schema.empty() ? "" : "flatbuffer");
    if (!id) return Result<>::failure(id.error());
    channel = channels_.emplace(std::string(topic), id.value()).first;
    if (on_new_channel) on_new_channel(topic, schema);
  }
  return writer_.write(channel->second, receive_time_ns, receive_time_ns, payload);
}

std::uint64_t realtime_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000u + static_cast<std::uint64_t>(ts.tv_nsec);
}

namespace {
std::string human_bytes(std::uint64_t n) {
  char buf[32];
  if (n < 10 * 1024) {
    std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(n));
  } else if (n < 10 * 1024 * 1024) {
    std::snprintf(buf, sizeof buf, "%.1f KiB", static_cast<double>(n) / 1024.0);
  } else {
    std::snprintf(buf, sizeof buf, "%.1f MiB", static_cast<double>(n) / (1024.0 * 1024.0));
  }
  return buf;
}

std::string host_name() {
  char buf[256] = {};
  return gethostname(buf, sizeof buf - 1) == 0 ? std::string(buf) : std::string();
}
}  // namespace

Result<RecordSummary> run_recording(const RecordOptions& options, const std::atomic<bool>& stop,
                                    const std::function<void(const std::string&)>& say) {
  using Clock = std::chrono::steady_clock;
  using Failure = Result<RecordSummary>;
  zmq::context_t context(1);

  // Connect before creating the file: a malformed endpoint leaves no empty recording behind.
  std::optional<bus::Subscriber> sub;
  try {
    bus::SocketOptions socket_options;
    socket_options.receive_hwm = 100000;  // absorb a disk stall rather than drop
    sub.emplace(context, options.backend, socket_options);
    if (options.topics.empty()) sub->subscribe("");
    for (const auto& prefix : options.topics) sub->subscribe(prefix);
  } catch (const zmq::error_t& e) {
    return Failure::failure("cannot connect to backend '" + options.backend + "': " + e.what() +
                            " (expected e.g. tcp://127.0.0.1:5556)");
  }

  auto created = mcap::Writer::create(options.out, options.writer);
  if (!created) return Failure::failure(created.error());
  mcap::Writer& writer = *created.value();

  std::string topics;
  for (const auto& t : options.topics) topics += (topics.empty() ? "" : " ") + t;
  auto meta = writer.add_metadata(
      "jetswarm", {{"recorder", "swarm-record"},
                   {"protocol", std::to_string(bus::kProtocolMajor) + "." + std::to_string(bus::kProtocolMinor)},
                   {"backend", options.backend},
                   {"topics", topics.empty() ? "(all)" : topics},
                   {"host", host_name()},
                   {"log_time", "recorder CLOCK_REALTIME at receipt, ns since the Unix epoch"},
                   {"publish_time", "same as log_time (payload stamps are the publisher's CLOCK_MONOTONIC)"},
                   {"foxglove", options.foxglove ? "channels /jetswarm/scene, /tf, ... (docs/FOXGLOVE.md)" : "off"}});
  if (!meta) return Failure::failure(meta.error());

  Recorder recorder(writer);
  std::optional<foxglove::McapSink> fox;
  if (options.foxglove) fox.emplace(writer);
  recorder.on_new_channel = [&](std::string_view topic, std::string_view schema) {
    say("new channel " + std::string(topic) + " (" +
        (schema.empty() ? "no schema: unknown topic" : std::string(schema)) + ")");
  };

  const auto start = Clock::now();
  const auto seconds = [](double s) {
    return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
  };
  const auto deadline = options.duration_s ? start + seconds(*options.duration_s) : Clock::time_point::max();
  const bool progress = options.progress_interval_s > 0;
  auto next_progress = progress ? start + seconds(options.progress_interval_s) : Clock::time_point::max();
  bool warned_silent = false;
  const auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const auto progress_line = [&] {
    const auto& s = writer.stats();
    char buf[160];
    std::snprintf(buf, sizeof buf, "%.1f s: %llu messages on %zu channels, %s written (%u chunks)", elapsed(),
                  static_cast<unsigned long long>(s.messages), recorder.channels(), human_bytes(s.file_bytes).c_str(),
                  s.chunks);
    return std::string(buf);
  };

  // Receives one message (waiting up to `timeout`) and records it. False when nothing came;
  // an error when the socket or the file failed. A signal interrupting the wait is "nothing came".
  std::string error;
  const auto take_one = [&](std::chrono::milliseconds timeout) {
    std::optional<bus::Subscriber::Raw> raw;
    try {
      raw = sub->receive_raw(timeout);
    } catch (const zmq::error_t& e) {
      if (e.num() != EINTR) error = "receiving from " + options.backend + ": " + e.what();
      return false;
    }
    if (!raw) return false;
    const std::string_view topic(static_cast<const char*>(raw->topic.data()), raw->topic.size());
    const mcap::Bytes payload(static_cast<const std::uint8_t*>(raw->payload.data()), raw->payload.size());
    const auto t_ns = realtime_ns();
    if (auto r = recorder.record(topic, payload, t_ns); !r) error = r.error().message;
    if (fox && error.empty())
      if (auto r = fox->on_bus(topic, std::as_bytes(payload), t_ns); !r) error = r.error().message;
    return error.empty();
  };

  say("recording " + options.backend + " -> " + options.out + " (Ctrl-C or SIGTERM stops and closes the file)");
  while (!stop.load() && Clock::now() < deadline) {
    take_one(std::chrono::milliseconds(100));
    if (!error.empty()) return Failure::failure(error);
    if (auto r = writer.flush_due(realtime_ns()); !r) return Failure::failure(r.error());
    const auto now = Clock::now();
    if (!warned_silent && writer.stats().messages == 0 && now - start > std::chrono::seconds(5)) {
      warned_silent = true;
      say("no messages from " + options.backend + " after 5 s: is swarm-broker running there (its backend)?");
    }
    if (now >= next_progress) {
      say(progress_line());
      next_progress = now + seconds(options.progress_interval_s);
    }
  }
  // What already arrived is recorded before closing (bounded: a flooding bus cannot hold the stop).
  const auto drain_until = Clock::now() + std::chrono::seconds(1);
  while (Clock::now() < drain_until && take_one(std::chrono::milliseconds(0))) {
  }
  if (!error.empty()) return Failure::failure(error);
  if (auto r = writer.close(); !r) return Failure::failure(r.error());
  say("closed " + options.out + ": " + progress_line());
  return RecordSummary{writer.stats(), elapsed()};
}

}  // namespace jetswarm::record
