// The frame stream (swarm-sim world --frames-bind to swarm-vision --source zmq:EP#ID): a rendered frame over
// real ZeroMQ sockets on loopback arrives with its capture stamp, size and pixels; a reader that fell behind
// gets the newest frame; a silent stream is an unplugged camera. Every wait is bounded.
#include <doctest/doctest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <thread>

#include "jetswarm/vision/capture.hpp"
#include "jetswarm/vision/frame_stream.hpp"
#include "jetswarm/vision/render.hpp"
#include "scene.hpp"

using namespace jetswarm::vision;
using namespace std::chrono_literals;

namespace {

cv::Mat rendered_frame() {
  const auto cfg = test::config();
  RenderOptions look = RenderOptions::from_config(cfg);
  look.noise_sigma = 3.0;
  look.supersampling = 1;
  const std::vector<RenderedRobot> robots = {{1, 0.8, 0.7, 0.3, true, true}, {2, 1.6, 1.2, -1.0, true, true}};
  const std::vector<RenderedObstacle> obstacles = {{1.2, 0.5, 0.1, 0.15}};
  return render_frame(test::camera_720p(), test::floor_frame(), robots, obstacles, look);
}

std::unique_ptr<FrameSource> source_for(const std::string& endpoint, int id) {
  CameraConfig c;
  c.source = "zmq:" + endpoint + "#" + std::to_string(id);
  auto s = make_source(c);
  REQUIRE(s->kind() == SourceKind::stream);
  REQUIRE(s->open());
  return s;
}

// Publishes `frame` as camera `id` until the source reads one (ZeroMQ's slow joiner drops what is sent before
// the subscription is through); at most 10 s. Returns the headers sent, the last one last.
std::vector<StreamFrameHeader> publish_until_read(FramePublisher& pub, FrameSource& src, const cv::Mat& frame, int id,
                                                  cv::Mat& got) {
  std::vector<StreamFrameHeader> sent;
  StreamFrameHeader h{id, 0, 100.0, frame.cols, frame.rows};
  const auto until = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < until) {
    ++h.frame_seq;
    h.capture_time_s += 1.0 / 30.0;
    REQUIRE(pub.publish(h, frame));
    sent.push_back(h);
    if (src.read(got)) return sent;
  }
  FAIL("no frame arrived in 10 s");
  return sent;
}

}  // namespace

TEST_CASE("a rendered frame sent on the stream arrives with its capture stamp, its size and the same pixels") {
  zmq::context_t ctx(1);
  FramePublisher pub(ctx, "tcp://127.0.0.1:*");
  REQUIRE(pub.endpoint().starts_with("tcp://127.0.0.1:"));
  const cv::Mat frame = rendered_frame();
  auto src = make_stream_source({pub.endpoint(), 2}, 0.2);  // a short silence: read() returns within 0.2 s
  REQUIRE(src->open());
  cv::Mat got;
  const auto sent = publish_until_read(pub, *src, frame, 2, got);
  // The stamp is a header's, bit for bit (the frame that arrived may be one sent before the last, still on its
  // way when the read before gave up): poses carry the frame's capture time, not its arrival.
  REQUIRE(src->recorded_stamp_s().has_value());
  CHECK(std::any_of(sent.begin(), sent.end(),
                    [&](const StreamFrameHeader& h) { return h.capture_time_s == *src->recorded_stamp_s(); }));
  CHECK(got.size() == frame.size());
  CHECK(got.type() == CV_8UC3);
  CHECK(cv::norm(got, frame, cv::NORM_INF) == 0.0);
}

TEST_CASE("a reader subscribes to its own camera's frames only") {
  zmq::context_t ctx(1);
  FramePublisher pub(ctx, "tcp://127.0.0.1:*");
  const cv::Mat one(48, 64, CV_8UC3, cv::Scalar(1, 1, 1));
  const cv::Mat ten(48, 64, CV_8UC3, cv::Scalar(10, 10, 10));
  auto src = source_for(pub.endpoint(), 1);
  cv::Mat got;
  publish_until_read(pub, *src, one, 1, got);
  // Camera 10's topic (frame/10/) does not match camera 1's prefix (frame/1/).
  for (int i = 0; i < 5; ++i) REQUIRE(pub.publish({10, 1, 200.0, ten.cols, ten.rows}, ten));
  REQUIRE(pub.publish({1, 1000, 300.0, one.cols, one.rows}, one));
  bool newest = false;
  for (int i = 0; i < 10 && !newest && src->read(got); ++i) {  // a frame of the first loop may come first
    CHECK(*src->recorded_stamp_s() != 200.0);
    CHECK(got.at<cv::Vec3b>(0, 0)[0] == 1);
    newest = *src->recorded_stamp_s() == 300.0;
  }
  CHECK(newest);
}

TEST_CASE("a reader that fell behind gets the newest frame and counts the ones it skipped") {
  zmq::context_t ctx(1);
  FramePublisher pub(ctx, "tcp://127.0.0.1:*");
  const cv::Mat small(48, 64, CV_8UC3, cv::Scalar(0, 0, 0));
  auto src = source_for(pub.endpoint(), 0);
  cv::Mat got;
  const auto first = publish_until_read(pub, *src, small, 0, got).back();
  const std::uint64_t dropped_before = src->dropped();
  // Five frames while the reader is busy (20 ms apart: each reaches the reader's side before the next).
  double newest_stamp = 0.0;
  for (int k = 1; k <= 5; ++k) {
    cv::Mat f(48, 64, CV_8UC3, cv::Scalar(k, k, k));
    newest_stamp = first.capture_time_s + k;
    REQUIRE(pub.publish({0, first.frame_seq + static_cast<std::uint64_t>(k), newest_stamp, f.cols, f.rows}, f));
    std::this_thread::sleep_for(20ms);
  }
  REQUIRE(src->read(got));
  CHECK(*src->recorded_stamp_s() == newest_stamp);
  CHECK(got.at<cv::Vec3b>(10, 10)[0] == 5);
  CHECK(src->dropped() - dropped_before >= 4);  // frames 1-4 were queued and skipped
}

TEST_CASE("a silent stream is an unplugged camera: reopened, and its frames taken with their stamps once it sends") {
  const std::string endpoint =
      "ipc://" + (std::filesystem::temp_directory_path() / ("jetswarm-frames-" + std::to_string(::getpid()))).string();
  CaptureOptions o;
  o.reopen_delay_s = 0.05;
  CaptureThread capture(make_stream_source({endpoint, 4}, 0.1), o);
  // Nobody sends: no frame, and the capture thread reopens the stream after each silence.
  CHECK_FALSE(capture.next(0.5).has_value());
  CHECK(capture.stats().reopens >= 2);
  CHECK_FALSE(capture.finished());
  // The world comes up: its frames arrive, stamped with their headers' capture times.
  zmq::context_t ctx(1);
  FramePublisher pub(ctx, endpoint);
  const cv::Mat f(48, 64, CV_8UC3, cv::Scalar(7, 7, 7));
  std::optional<CapturedFrame> got;
  std::vector<double> sent;
  for (int i = 0; i < 100 && !got; ++i) {
    sent.push_back(500.0 + 0.05 * i);
    REQUIRE(pub.publish({4, static_cast<std::uint64_t>(i + 1), sent.back(), f.cols, f.rows}, f));
    got = capture.next(0.05);
  }
  REQUIRE(got.has_value());
  // One of the stamps sent, exactly (not the time it arrived, which is later than all of them here).
  CHECK(std::find(sent.begin(), sent.end(), got->capture_time_s) != sent.end());
  CHECK(got->bgr.size() == f.size());
  capture.stop();
  std::filesystem::remove(endpoint.substr(6));
}

TEST_CASE(
    "a stream source is zmq:EP#ID, and zmq:EP takes the config's camera id, anything else is refused with the reason") {
  const auto a = parse_stream_spec("zmq:tcp://127.0.0.1:5600#3", 0);
  REQUIRE(a.has_value());
  REQUIRE(*a);
  CHECK(a->value().endpoint == "tcp://127.0.0.1:5600");
  CHECK(a->value().camera_id == 3);
  const auto b = parse_stream_spec("zmq:ipc:///tmp/frames", 7);
  REQUIRE(b.has_value());
  REQUIRE(*b);
  CHECK(b->value().endpoint == "ipc:///tmp/frames");
  CHECK(b->value().camera_id == 7);
  for (const char* bad : {"zmq:tcp://127.0.0.1:5600#x", "zmq:tcp://127.0.0.1:5600#64", "zmq:localhost"}) {
    const auto r = parse_stream_spec(bad, 0);
    REQUIRE(r.has_value());
    CHECK_FALSE(*r);
  }
  CHECK_FALSE(parse_stream_spec("0", 0).has_value());
  CHECK_FALSE(parse_stream_spec("/dev/video0", 0).has_value());
  // A bad spec is a source whose open() says why (the capture thread logs it and keeps trying).
  CameraConfig c;
  c.source = "zmq:localhost";
  CHECK_FALSE(make_source(c)->open());
}
