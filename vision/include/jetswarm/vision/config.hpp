// swarm-vision's configuration (TOML, read through jetswarm::config): camera and calibration files,
// tag geometry and colours, the robots' tags, obstacles and the tracker's limits. docs/VISION.md
// shows a complete file.
#pragma once

#include <cstdint>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "jetswarm/vision/camera.hpp"

namespace jetswarm {
class ConfigNode;
}

namespace jetswarm::vision {

/// An HSV box in OpenCV's units (hue 0..179, saturation and value 0..255). hue_min > hue_max wraps
/// around 180, which is how red (about 170..8) is written.
struct HsvRange {
  int hue_min = 0;
  int hue_max = 179;
  int sat_min = 0;
  int sat_max = 255;
  int val_min = 0;
  int val_max = 255;
  bool wraps() const { return hue_min > hue_max; }
  bool contains(int hue, int sat, int val) const;
};

/// A tag colour: its thresholds and the BGR it is drawn with (renderer, --show).
struct TagColor {
  std::string name;
  HsvRange hsv;
  cv::Vec3b bgr;
};

/// Built-in colours with thresholds that suit printed tags under ordinary lab light: red, orange,
/// yellow, green, cyan, blue, magenta. A config's [colors.NAME] table overrides or adds to them.
std::optional<TagColor> builtin_color(std::string_view name);
std::vector<std::string> builtin_color_names();

/// mask = 255 where `hsv` (CV_8UC3, HSV_FULL=false) lies inside `range` (two inRange calls when the hue wraps).
void hsv_mask(const cv::Mat& hsv, const HsvRange& range, cv::Mat& mask);

enum class TagKind : std::uint8_t { color, aruco };

/// One robot's tags: two colours (front and back), or one ArUco marker id.
struct RobotTags {
  std::uint16_t id = 0;
  std::string front;  // colour names (TagKind::color)
  std::string back;
  int aruco_id = -1;  // marker id (TagKind::aruco)
};

struct TagGeometry {
  TagKind kind = TagKind::color;
  double diameter_m = 0.05;            // colour tag diameter
  double spacing_m = 0.07;             // centre-to-centre distance of a robot's two tags
  double height_m = 0.10;              // above the floor: pixels are mapped to this plane (parallax)
  double angle_offset_rad = 0.0;       // heading = atan2(front - back) + offset (paper eq 6; pi/2 for side by side)
  double center_ahead_m = 0.0;         // the tags' midpoint lies this far ahead of the axle centre
  double spacing_tolerance_m = 0.012;  // a front/back pair whose spacing is off by more is no robot
  double max_hidden_share = 0.25;      // a tag hidden by more (area or shape against the expected) is no robot
  double aruco_size_m = 0.06;          // ArUco marker side (black border included)
  std::string aruco_dictionary = "DICT_4X4_50";
};

struct ObstacleConfig {
  std::string color;           // empty: no obstacle detection
  double height_m = 0.0;       // height of the obstacles' tops (cylinders standing on the floor)
  bool walls = true;           // the side walls show (same colour): the silhouette is the whole cylinder;
                               // false: only the top is the obstacle colour (a marker on top)
  double min_radius_m = 0.02;  // smaller blobs are noise
  double change_m = 0.01;      // republish when a centre or radius moves by more
  int period_frames = 15;      // whole-frame obstacle search every this many frames
};

struct TrackingConfig {
  double lost_after_s = 0.3;   // track dropped after this long undetected (robots stop by their watchdog)
  double max_speed_mps = 0.8;  // jump gate: faster than the robot can move is a false detection
  double max_turn_rate_radps = 8.0;
  double jump_margin_m = 0.02;  // allowance above max_speed * dt (3 sigma of noise, latency jitter)
  double jump_margin_rad = 0.15;
  double window_margin_m = 0.04;    // extra window around the predicted tags
  int reacquire_period_frames = 3;  // while a robot is missing, search the whole frame this often
  double velocity_smoothing = 0.5;  // weight of the newest velocity sample (0..1]
  int acquisition_scale = 0;        // the whole-frame search runs on an image this many times smaller;
                                    // 0: chosen so that a tag is about 8 px across there (at least 2)
  int morph_kernel_px = 3;          // morphological opening (0: none)
};

struct CameraConfig {
  std::string source = "0";      // V4L2 index or /dev/videoN, a video file, or a folder of images
  std::string calibration_file;  // OpenCV YAML (swarm-calibrate intrinsics)
  std::string floor_file;        // OpenCV YAML (swarm-calibrate floor)
  int width = 1280;
  int height = 720;
  double fps = 30.0;  // requested from a camera; replay pace for files and folders
  // Several cameras (docs/VISION.md): the id in every message this camera publishes (0..63, distinct per
  // camera), and the width of the band along the image border over which a robot's quality fades to 0 as its
  // tags near the edge (0: no fade). Readers fuse cameras weighted by quality: with a fade the fused pose
  // blends across an overlap strip instead of switching cameras.
  int id = 0;
  double border_fade_px = 0.0;
  // V4L2 controls that keep tag colours stable (docs/VISION.md, "Camera controls"); unset: the
  // camera's own (automatic) setting is left alone.
  std::string fourcc;                     // pixel format, e.g. "MJPG" (needed for 720p/1080p at 30 fps on USB 2)
  std::optional<double> exposure;         // fixed exposure (V4L2 exposure_time_absolute, 100 us units); auto off
  std::optional<double> white_balance_k;  // fixed white balance temperature (K); auto off
  std::optional<double> focus;            // fixed focus (V4L2 focus_absolute); autofocus off
};

struct VisionConfig {
  CameraConfig camera;
  std::string frontend = "tcp://127.0.0.1:5555";  // the broker's, for publishing
  std::string backend = "tcp://127.0.0.1:5556";   // for --show, which draws the operator's goal
  bool per_robot_topics = false;                  // also publish pose/<id>/
  TagGeometry tags;
  std::map<std::string, TagColor, std::less<>> colors;  // every colour the config uses, resolved
  std::vector<RobotTags> robots;
  ObstacleConfig obstacles;
  TrackingConfig tracking;
  double body_radius_m = 0.08;  // the robot's top plate (renderer; keeps obstacle blobs off robots)

  const TagColor& color(std::string_view name) const;
};

/// Reads and checks a vision config: unknown keys, duplicate ids, colours that are not defined, a
/// robot whose two tags share a colour, two robots with the same pair. Relative file names are
/// resolved against the config file's folder.
Result<VisionConfig> load_vision_config(const std::string& path);
/// The same from text (tests); `base_dir` resolves relative file names.
Result<VisionConfig> parse_vision_config(std::string_view text, const std::string& source_name,
                                         const std::string& base_dir = ".");
/// Throws ConfigError (FILE:LINE:COL: KEY: problem).
VisionConfig vision_config_from(const ConfigNode& root, const std::string& base_dir);

/// The [colors.NAME] tables for the given colours, as TOML text (what `tune` saves).
std::string colors_to_toml(const VisionConfig& config);
/// Replaces the [colors.*] tables of a config file with `colors_to_toml(config)`, keeping every other line.
Result<> save_colors(const VisionConfig& config, const std::string& path);

}  // namespace jetswarm::vision
