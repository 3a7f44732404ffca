// A camera's frames over ZeroMQ: how `swarm-sim world --render --frames-bind EP` hands each rendered camera's
// frames to its own swarm-vision process (`--source zmq:EP#ID`), as a camera cable would. One PUB socket bound
// by the world; one SUB per swarm-vision. Each frame is [topic `frame/<camera id>/`, a CameraFrame header
// (shared/bus/schema/jetswarm.fbs: camera id, frame seq, capture stamp, width, height, format), the pixels].
// The capture stamp is the world's monotonic clock, which swarm-vision on the same host shares: poses carry
// the frame's true capture time. docs/VISION.md "Several cameras".
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <zmq.hpp>

#include "jetswarm/result.hpp"
#include "jetswarm/vision/capture.hpp"

namespace jetswarm::vision {

/// `frame/<camera id>/` (ids end with '/', so `frame/1/` does not match `frame/10/`).
std::string frame_topic(int camera_id);

/// What a stream frame's header says.
struct StreamFrameHeader {
  int camera_id = 0;
  std::uint64_t frame_seq = 0;
  double capture_time_s = 0.0;
  int width_px = 0;
  int height_px = 0;
};

/// The world's side: binds one PUB socket and publishes BGR frames (CV_8UC3) on it. The pixels are sent
/// without a copy (the frame's buffer is kept alive until ZeroMQ has sent it); a subscriber that falls
/// behind loses old frames at the small high-water mark instead of queueing them.
class FramePublisher {
 public:
  /// Binds `endpoint` (`tcp://127.0.0.1:*` picks a free port; `ipc:///tmp/NAME`). Throws zmq::error_t.
  FramePublisher(zmq::context_t& context, const std::string& endpoint);
  /// The endpoint bound, with the port filled in.
  std::string endpoint() const;
  /// False (nothing sent) for a frame that is not CV_8UC3, or when ZeroMQ refuses it.
  bool publish(const StreamFrameHeader& header, const cv::Mat& bgr);

 private:
  zmq::socket_t socket_;
};

/// `zmq:EP#ID` (EP a ZeroMQ endpoint, ID the camera id; `zmq:EP` takes `default_camera_id`): the endpoint and
/// the camera id, or why the spec is not one. nullopt when the spec does not start with `zmq:`.
struct StreamSpec {
  std::string endpoint;
  int camera_id = 0;
};
std::optional<Result<StreamSpec>> parse_stream_spec(std::string_view spec, int default_camera_id);

/// The swarm-vision side (make_source does this for a `zmq:` spec): a FrameSource that connects a SUB socket
/// to the endpoint, reads only its camera's topic and hands back the newest frame (older ones still queued are
/// dropped, and counted); recorded_stamp_s() is the header's capture stamp. No frame for `silence_s`: read()
/// returns false, which CaptureThread treats as an unplugged camera (logged, reopened every second).
std::unique_ptr<FrameSource> make_stream_source(const StreamSpec& spec, double silence_s = 1.0);

}  // namespace jetswarm::vision
