#include "jetswarm/vision/frame_stream.hpp"

#include <spdlog/spdlog.h>

#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <vector>

#include "jetswarm/bus/messages.hpp"
#include "jetswarm_generated.h"

namespace jetswarm::vision {

namespace {

// Frames queued beyond these are dropped, never kept: the reader wants the newest frame, not a backlog. The
// reader's queue is the larger so that what a drain finds is there at once (a frame still in the kernel's
// socket buffer is moved into it by ZeroMQ's I/O thread a moment later: a drain that stopped there would take
// an older frame).
constexpr int kSendHwm = 2;
constexpr int kReceiveHwm = 8;

std::optional<StreamFrameHeader> decode_header(const zmq::message_t& m, std::string& why) {
  const auto* data = static_cast<const std::uint8_t*>(m.data());
  flatbuffers::Verifier verifier(data, m.size(), /*max_depth=*/4, /*max_tables=*/8);
  if (!verifier.VerifyBuffer<wire::CameraFrame>(nullptr)) {
    why = "corrupt header";
    return std::nullopt;
  }
  const auto* h = flatbuffers::GetRoot<wire::CameraFrame>(data);
  if (h->protocol()->major_version() != bus::kProtocolMajor) {
    why = "protocol major " + std::to_string(h->protocol()->major_version()) + ", this reader speaks " +
          std::to_string(bus::kProtocolMajor);
    return std::nullopt;
  }
  if (h->format() != wire::PixelFormat_Bgr8) {
    why = "pixel format " + std::to_string(static_cast<int>(h->format())) + " (only Bgr8)";
    return std::nullopt;
  }
  if (!std::isfinite(h->capture_time_s()) || h->width_px() == 0 || h->height_px() == 0 || h->width_px() > 16384 ||
      h->height_px() > 16384) {
    why = "capture_time_s, width_px or height_px out of range";
    return std::nullopt;
  }
  return StreamFrameHeader{h->camera_id(), h->frame_seq(), h->capture_time_s(), static_cast<int>(h->width_px()),
                           static_cast<int>(h->height_px())};
}

class StreamSource final : public FrameSource {
 public:
  StreamSource(StreamSpec spec, double silence_s) : spec_(std::move(spec)), silence_s_(silence_s) {}

  Result<> open() override {
    close();
    try {
      socket_.emplace(context_, zmq::socket_type::sub);
      socket_->set(zmq::sockopt::rcvhwm, kReceiveHwm);
      socket_->set(zmq::sockopt::linger, 0);
      socket_->set(zmq::sockopt::subscribe, frame_topic(spec_.camera_id));
      socket_->connect(spec_.endpoint);
    } catch (const zmq::error_t& e) {
      socket_.reset();
      return Result<>::failure(describe() + ": " + e.what());
    }
    return {};
  }

  bool read(cv::Mat& frame) override {
    if (!socket_) return false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(silence_s_);
    // Wait for a frame, then take whatever else is queued already: the newest wins.
    std::vector<zmq::message_t> newest;
    std::optional<StreamFrameHeader> header;
    std::uint64_t taken = 0;
    while (true) {
      const bool have = header.has_value();
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (!have && left.count() <= 0) return false;
      zmq::pollitem_t item{static_cast<void*>(*socket_), 0, ZMQ_POLLIN, 0};
      try {
        if (zmq::poll(&item, 1, have ? std::chrono::milliseconds(0) : left) <= 0) {
          if (have) break;
          continue;
        }
        std::vector<zmq::message_t> parts;
        do {
          parts.emplace_back();
          if (!socket_->recv(parts.back(), zmq::recv_flags::dontwait)) break;
        } while (parts.back().more());
        std::string why;
        std::optional<StreamFrameHeader> h;
        if (parts.size() != 3) {
          why = std::to_string(parts.size()) + " frames, not 3 (topic, header, pixels)";
        } else if (h = decode_header(parts[1], why); h) {
          const std::size_t expected =
              static_cast<std::size_t>(h->width_px) * static_cast<std::size_t>(h->height_px) * 3;
          if (h->camera_id != spec_.camera_id)
            why =
                "camera " + std::to_string(h->camera_id) + " on camera " + std::to_string(spec_.camera_id) + "'s topic";
          else if (parts[2].size() != expected)
            why = std::to_string(parts[2].size()) + " bytes of pixels for " + std::to_string(h->width_px) + "x" +
                  std::to_string(h->height_px) + " BGR";
        }
        if (!why.empty()) {
          refuse(why);
          continue;
        }
        // Frames lost on the way (a full queue at either end) and frames skipped here for a newer one.
        if (last_seq_ && h->frame_seq > *last_seq_ + 1) dropped_ += h->frame_seq - *last_seq_ - 1;
        last_seq_ = h->frame_seq;
        if (++taken > 1) ++dropped_;
        header = h;
        newest = std::move(parts);
      } catch (const zmq::error_t& e) {
        if (e.num() == EINTR) continue;  // a signal: the capture thread's stop flag decides
        spdlog::warn("{}: {}", describe(), e.what());
        return false;
      }
    }
    // One copy out of ZeroMQ's buffer: the frame outlives the message (the capture thread hands it on).
    cv::Mat(header->height_px, header->width_px, CV_8UC3, newest[2].data()).copyTo(frame);
    stamp_ = header->capture_time_s;
    return true;
  }

  void close() override { socket_.reset(); }
  SourceKind kind() const override { return SourceKind::stream; }
  std::string describe() const override {
    return "frame stream " + spec_.endpoint + " camera " + std::to_string(spec_.camera_id);
  }
  std::optional<double> recorded_stamp_s() const override { return stamp_; }
  std::uint64_t dropped() const override { return dropped_.load(); }

 private:
  void refuse(const std::string& why) {
    ++refused_;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_refusal_log_ >= std::chrono::seconds(5)) {
      spdlog::warn("{}: frame refused: {} ({} refused in all)", describe(), why, refused_);
      last_refusal_log_ = now;
    }
  }

  StreamSpec spec_;
  double silence_s_;
  zmq::context_t context_{1};
  std::optional<zmq::socket_t> socket_;
  std::optional<double> stamp_;
  std::optional<std::uint64_t> last_seq_;
  std::atomic<std::uint64_t> dropped_{0};
  std::uint64_t refused_ = 0;
  std::chrono::steady_clock::time_point last_refusal_log_{};
};

}  // namespace

std::string frame_topic(int camera_id) { return "frame/" + std::to_string(camera_id) + "/"; }

FramePublisher::FramePublisher(zmq::context_t& context, const std::string& endpoint)
    : socket_(context, zmq::socket_type::pub) {
  socket_.set(zmq::sockopt::sndhwm, kSendHwm);
  socket_.set(zmq::sockopt::linger, 0);
  socket_.bind(endpoint);
}

std::string FramePublisher::endpoint() const { return socket_.get(zmq::sockopt::last_endpoint); }

bool FramePublisher::publish(const StreamFrameHeader& header, const cv::Mat& bgr) {
  if (bgr.type() != CV_8UC3 || bgr.empty()) return false;
  flatbuffers::FlatBufferBuilder b(128);
  const wire::ProtocolVersion version(bus::kProtocolMajor, bus::kProtocolMinor);
  b.Finish(wire::CreateCameraFrame(b, &version, static_cast<std::uint16_t>(header.camera_id), header.frame_seq,
                                   header.capture_time_s, static_cast<std::uint32_t>(bgr.cols),
                                   static_cast<std::uint32_t>(bgr.rows), wire::PixelFormat_Bgr8));
  // The pixels without a copy: a reference to the frame's buffer travels with the message and is released
  // when ZeroMQ is done with it (from its I/O thread: cv::Mat's count is atomic).
  const cv::Mat contiguous = bgr.isContinuous() ? bgr : bgr.clone();
  auto* keep = new cv::Mat(contiguous);
  zmq::message_t pixels(
      keep->data, keep->total() * keep->elemSize(), [](void*, void* hint) { delete static_cast<cv::Mat*>(hint); },
      keep);
  const std::string topic = frame_topic(header.camera_id);
  try {
    if (!socket_.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait)) return false;
    socket_.send(zmq::const_buffer(b.GetBufferPointer(), b.GetSize()),
                 zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    return socket_.send(pixels, zmq::send_flags::dontwait).has_value();
  } catch (const zmq::error_t& e) {
    if (e.num() == EINTR) return false;
    throw;
  }
}

std::optional<Result<StreamSpec>> parse_stream_spec(std::string_view spec, int default_camera_id) {
  if (!spec.starts_with("zmq:")) return std::nullopt;
  std::string_view rest = spec.substr(4);
  StreamSpec out;
  out.camera_id = default_camera_id;
  if (const auto hash = rest.rfind('#'); hash != std::string_view::npos) {
    const std::string_view id = rest.substr(hash + 1);
    int v = -1;
    const auto [end, ec] = std::from_chars(id.data(), id.data() + id.size(), v);
    if (ec != std::errc{} || end != id.data() + id.size() || v < 0 || v >= static_cast<int>(bus::kMaxCameras))
      return Result<StreamSpec>::failure("source " + std::string(spec) + ": the camera id after '#' must be 0.." +
                                         std::to_string(bus::kMaxCameras - 1));
    out.camera_id = v;
    rest = rest.substr(0, hash);
  }
  if (rest.find("://") == std::string_view::npos)
    return Result<StreamSpec>::failure("source " + std::string(spec) +
                                       ": zmq:EP#ID needs a ZeroMQ endpoint, e.g. zmq:tcp://127.0.0.1:5600#1");
  out.endpoint = std::string(rest);
  return Result<StreamSpec>(out);
}

std::unique_ptr<FrameSource> make_stream_source(const StreamSpec& spec, double silence_s) {
  return std::make_unique<StreamSource>(spec, silence_s);
}

}  // namespace jetswarm::vision
