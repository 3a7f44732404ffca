#include "jetswarm/vision/pipeline.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "tag_visibility.hpp"

namespace jetswarm::vision {

bus::Poses FrameResult::poses_message() const {
  bus::Poses m;
  m.camera_id = camera_id;
  m.frame_seq = frame_seq;
  m.capture_time_s = capture_time_s;
  m.robots = poses;
  return m;
}

bus::Obstacles FrameResult::obstacles_message() const {
  bus::Obstacles m;
  m.camera_id = camera_id;
  m.stamp_s = capture_time_s;
  m.circles = obstacles;
  return m;
}

std::string poses_json_line(const FrameResult& r, std::uint64_t source_index) {
  std::string out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "{\"frame\": %llu, \"seq\": %llu, \"stamp_s\": %.6f, \"refused\": %s, \"robots\": [",
                static_cast<unsigned long long>(source_index), static_cast<unsigned long long>(r.frame_seq),
                r.capture_time_s, r.refused ? "true" : "false");
  out += buf;
  for (std::size_t i = 0; i < r.poses.size(); ++i) {
    const auto& p = r.poses[i];
    std::snprintf(buf, sizeof buf,
                  "%s{\"id\": %u, \"x_m\": %.6f, \"y_m\": %.6f, \"heading_rad\": %.6f, \"quality\": %.4f, "
                  "\"lost\": %s}",
                  i ? ", " : "", static_cast<unsigned>(p.id), p.x_m, p.y_m, p.heading_rad, p.quality,
                  p.lost ? "true" : "false");
    out += buf;
  }
  out += "], \"obstacles\": [";
  for (std::size_t i = 0; i < r.obstacles.size(); ++i) {
    const auto& c = r.obstacles[i];
    std::snprintf(buf, sizeof buf, "%s{\"x_m\": %.6f, \"y_m\": %.6f, \"radius_m\": %.6f}", i ? ", " : "", c.x_m, c.y_m,
                  c.radius_m);
    out += buf;
  }
  out += "]}";
  return out;
}

int aruco_dictionary_id(const std::string& name) {
  static const std::map<std::string, int, std::less<>> kDicts = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},   {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250}, {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100}, {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250}, {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
  };
  const auto it = kDicts.find(name);
  return it == kDicts.end() ? -1 : it->second;
}

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct Blob {
  cv::Point2d centroid_px;  // full-resolution image coordinates
  double area_px = 0.0;     // of the binary mask (the size gate)
  TagMoments moments;       // full resolution only: what of the tag is seen (tag_visibility.hpp)
};

struct Track {
  bool active = false;  // detected within lost_after_s: gate jumps, search a window
  bool ever_seen = false;
  Pose2 pose;
  double vx_mps = 0.0;
  double vy_mps = 0.0;
  double w_radps = 0.0;
  double last_seen_s = 0.0;
  double quality = 0.0;
  double ppm = 0.0;  // image scale near the robot at tag height
};

// One way of explaining two blobs as robot `robot`.
struct Candidate {
  std::size_t robot = 0;
  Pose2 pose;
  double quality = 0.0;
  double score = 0.0;  // lower is better
  cv::Point2d front_px;
  cv::Point2d back_px;
  double border_px = 1e9;  // the tags' distance from the nearest image edge (the border fade's input)
};

}  // namespace

struct Pipeline::Impl {
  VisionConfig cfg;
  FloorMapper mapper;
  std::vector<Track> tracks;
  PipelineStats stats;
  std::vector<cv::Rect> windows;
  std::vector<bus::Circle> obstacles;
  bool obstacles_known = false;
  std::uint64_t seq = 0;
  std::uint64_t last_full_seq = 0;
  std::uint64_t last_obstacle_seq = 0;
  bool always_full = false;
  double tag_radius_m = 0.0;
  int coarse_scale = 2;  // the whole-frame pass's reduction (tracking.acquisition_scale, or chosen)
  cv::Mat kernel;
  cv::Mat grow_kernel;
  cv::Ptr<cv::aruco::Dictionary> dictionary;
  cv::Ptr<cv::aruco::DetectorParameters> aruco_params;
  // Scratch buffers reused across frames (no allocation in steady state).
  cv::Mat hsv, mask, labels, cc_stats, cc_centroids, small;

  Impl(const CameraModel& camera, const FloorFrame& floor, const VisionConfig& config)
      : cfg(config), mapper(camera, floor), tracks(config.robots.size()) {
    tag_radius_m = 0.5 * cfg.tags.diameter_m;
    coarse_scale = cfg.tracking.acquisition_scale;
    if (coarse_scale == 0) {
      // A tag about 8 px across on the reduced image: 2 at 720p, 3 at 1080p with the same lens.
      const cv::Point2d centre_px(camera.image_size.width / 2.0, camera.image_size.height / 2.0);
      const auto at = mapper.to_floor(centre_px, cfg.tags.height_m);
      const double tag_px = at ? cfg.tags.diameter_m * ppm_at(*at) : 16.0;
      coarse_scale = std::clamp(static_cast<int>(std::lround(tag_px / 8.0)), 2, 8);
    }
    {
      const cv::Point2d centre_px(camera.image_size.width / 2.0, camera.image_size.height / 2.0);
      const auto at = mapper.to_floor(centre_px, cfg.tags.height_m);
      // The image scale falls to about 0.65 of the centre's in the corners (distortion, tilt).
      same_tag_px = std::max(1.0, 0.25 * cfg.tags.diameter_m * 0.65 * (at ? ppm_at(*at) : 0.0));
    }
    grow_kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7));
    if (cfg.tracking.morph_kernel_px > 0)
      kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                         cv::Size(cfg.tracking.morph_kernel_px, cfg.tracking.morph_kernel_px));
    if (cfg.tags.kind == TagKind::aruco) {
      const int id = aruco_dictionary_id(cfg.tags.aruco_dictionary);
      dictionary = cv::aruco::getPredefinedDictionary(id < 0 ? cv::aruco::DICT_4X4_50 : id);
      aruco_params = cv::aruco::DetectorParameters::create();
      aruco_params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_CONTOUR;
    }
  }

  // Distance of an image point from the nearest edge of the image, pixels.
  double border_distance(const cv::Point2d& p) const {
    const cv::Size size = mapper.camera().image_size;
    return std::min({p.x, p.y, size.width - 1.0 - p.x, size.height - 1.0 - p.y});
  }
  // 1 inside, falling linearly to 0 over border_fade_px towards the edge ([camera] border_fade_px; 0: off).
  double border_fade(double border_px) const {
    const double fade = cfg.camera.border_fade_px;
    return fade > 0.0 ? std::clamp(border_px / fade, 0.0, 1.0) : 1.0;
  }
  cv::Rect image_rect() const { return {0, 0, mapper.camera().image_size.width, mapper.camera().image_size.height}; }

  double ppm_at(const Vec2& p) const { return mapper.pixels_per_metre(p, cfg.tags.height_m); }

  // Blobs of one colour inside `roi` of the HSV window `hsv_roi` (whose top-left is roi.tl()).
  // Blobs touching the window's edge are cut off, so their centroid would be biased: dropped.
  // At full resolution (bgr_roi given) each centroid is then refined with chroma weights (below).
  void blobs(const cv::Mat& hsv_roi, cv::Rect roi, const TagColor& color, double expected_area_px, double scale,
             std::vector<Blob>& out, const cv::Mat& bgr_roi = cv::Mat(), bool open = true) {
    out.clear();
    hsv_mask(hsv_roi, color.hsv, mask);
    if (open && !kernel.empty()) cv::morphologyEx(mask, mask, cv::MORPH_OPEN, kernel);
    const int n = cv::connectedComponentsWithStats(mask, labels, cc_stats, cc_centroids, 8, CV_32S);
    for (int i = 1; i < n; ++i) {
      const int* s = cc_stats.ptr<int>(i);
      const double area = s[cv::CC_STAT_AREA] * scale * scale;
      if (area < 0.3 * expected_area_px || area > 3.0 * expected_area_px) continue;
      if (s[cv::CC_STAT_LEFT] == 0 || s[cv::CC_STAT_TOP] == 0 ||
          s[cv::CC_STAT_LEFT] + s[cv::CC_STAT_WIDTH] >= mask.cols ||
          s[cv::CC_STAT_TOP] + s[cv::CC_STAT_HEIGHT] >= mask.rows)
        continue;
      // Image moments of the binary blob (paper eq 2): centroid = (m10 / m00, m01 / m00).
      const double* c = cc_centroids.ptr<double>(i);
      cv::Point2d centroid(c[0], c[1]);
      TagMoments moments;
      if (!bgr_roi.empty()) {
        moments = refine(bgr_roi, hsv_roi, color.hsv, i, s);
        if (moments.covered_px > 0.0) centroid = moments.centroid_px;
      }
      out.push_back(
          {{roi.x + centroid.x * scale + 0.5 * (scale - 1.0), roi.y + centroid.y * scale + 0.5 * (scale - 1.0)},
           area,
           moments});
    }
  }

  // The binary blob's centroid moves by a tenth of a pixel with sensor noise on its boundary (a
  // degree of heading at 23 px tag spacing). Weighting by chroma (max - min of B, G, R), which is
  // linear in how much of a pixel the tag covers when the tag is blurred into a grey or dark
  // surround, uses the whole edge profile instead of one threshold crossing.
  // The same weights give the tag's covered area and second moments (tag_visibility.hpp): a part hidden
  // behind an obstacle has no chroma of the tag's hue.
  TagMoments refine(const cv::Mat& bgr_roi, const cv::Mat& hsv_roi, const HsvRange& range, int label, const int* st) {
    constexpr int kGrow = 3;  // px: covers the blur (sigma up to 1.2 px) beyond the threshold boundary
    const cv::Rect box = cv::Rect(st[cv::CC_STAT_LEFT] - kGrow, st[cv::CC_STAT_TOP] - kGrow,
                                  st[cv::CC_STAT_WIDTH] + 2 * kGrow, st[cv::CC_STAT_HEIGHT] + 2 * kGrow) &
                         cv::Rect(0, 0, bgr_roi.cols, bgr_roi.rows);
    cv::Mat region = labels(box) == label;
    cv::dilate(region, region, grow_kernel);
    // Hue within the colour's range widened a little: a neighbouring tag's fringe never counts.
    HsvRange wide = range;
    wide.hue_min = (range.hue_min + 180 - 6) % 180;
    wide.hue_max = (range.hue_max + 6) % 180;
    MomentSums sums;
    sums.origin = cv::Point2d(box.x, box.y);
    for (int y = 0; y < box.height; ++y) {
      const auto* m = region.ptr<unsigned char>(y);
      const auto* b = bgr_roi.ptr<cv::Vec3b>(box.y + y) + box.x;
      const auto* h = hsv_roi.ptr<cv::Vec3b>(box.y + y) + box.x;
      for (int x = 0; x < box.width; ++x) {
        if (m[x] == 0) continue;
        const bool hue_ok = wide.wraps() ? (h[x][0] >= wide.hue_min || h[x][0] <= wide.hue_max)
                                         : (h[x][0] >= wide.hue_min && h[x][0] <= wide.hue_max);
        if (!hue_ok) continue;
        const int hi = std::max({b[x][0], b[x][1], b[x][2]});
        const int lo = std::min({b[x][0], b[x][1], b[x][2]});
        const int w = std::max(0, hi - lo - kChromaFloor);
        if (w == 0) continue;
        sums.add(w, x, y);
      }
    }
    return sums.moments(st[cv::CC_STAT_AREA]);
  }
  static constexpr int kChromaFloor = 25;  // grey-level chroma of noise on the grey floor and dark body

  // The image's Jacobian at two floor points at tag height (one projection for both): pixels per metre
  // along x (column 0) and y.
  std::array<cv::Matx22d, 2> px_per_m(const Vec2& a, const Vec2& b) const {
    const double e = tag_radius_m;
    const double h = cfg.tags.height_m;
    const cv::Point3d pts[6] = {{a.x(), a.y(), h}, {a.x() + e, a.y(), h}, {a.x(), a.y() + e, h},
                                {b.x(), b.y(), h}, {b.x() + e, b.y(), h}, {b.x(), b.y() + e, h}};
    const auto px = mapper.to_pixels(pts);
    const auto at = [&](std::size_t k) {
      return cv::Matx22d(px[k + 1].x - px[k].x, px[k + 2].x - px[k].x, px[k + 1].y - px[k].y, px[k + 2].y - px[k].y) *
             (1.0 / e);
    };
    return {at(0), at(3)};
  }

  // Robot pose from its two tag centres (paper eqs 3-6): midpoint, atan2 and the mounting offset.
  std::optional<Candidate> pair(std::size_t robot, const Blob& front, const Blob& back) {
    const cv::Point2d px[2] = {front.centroid_px, back.centroid_px};
    const auto floor = mapper.to_floor(px, cfg.tags.height_m);
    if (!floor[0] || !floor[1]) return std::nullopt;
    const Vec2 d = *floor[0] - *floor[1];
    const double spacing_error = std::abs(d.norm() - cfg.tags.spacing_m);
    if (spacing_error > cfg.tags.spacing_tolerance_m) return std::nullopt;
    Candidate c;
    c.robot = robot;
    c.pose.heading_rad = wrap_angle(std::atan2(d.y(), d.x()) + cfg.tags.angle_offset_rad);
    const Vec2 centre = 0.5 * (*floor[0] + *floor[1]) - cfg.tags.center_ahead_m * unit(c.pose.heading_rad);
    c.pose.x_m = centre.x();
    c.pose.y_m = centre.y();
    // A tag hidden past max_hidden_share gives no pose (its centroid has moved toward the part seen).
    const auto [jf, jb] = px_per_m(*floor[0], *floor[1]);
    const double whole =
        std::max(covered_ratio(front.moments, jf, tag_radius_m), covered_ratio(back.moments, jb, tag_radius_m));
    const double hidden = std::max(hidden_share(front.moments, jf, tag_radius_m, whole),
                                   hidden_share(back.moments, jb, tag_radius_m, whole));
    if (hidden > cfg.tags.max_hidden_share) return std::nullopt;
    c.quality = std::clamp(
        (1.0 - spacing_error / cfg.tags.spacing_tolerance_m) * (1.0 - hidden / cfg.tags.max_hidden_share), 0.0, 1.0);
    c.score = spacing_error / cfg.tags.spacing_tolerance_m;
    c.front_px = front.centroid_px;
    c.back_px = back.centroid_px;
    for (const auto& b : {front, back})
      c.border_px = std::min(c.border_px, border_distance(b.centroid_px) - std::sqrt(b.area_px / kPi));
    return c;
  }

  // The tracker's gate: a detection farther than the robot can have moved since it was last seen is
  // a false one (another robot's tags, a reflection).
  // Robot i as published: its track's last pose; when not seen in this frame, lost, its quality fading
  // to 0 over lost_after_s.
  bus::RobotPose published(std::size_t i, double now_s, bool seen) const {
    const auto& t = tracks[i];
    bus::RobotPose rp;
    rp.id = cfg.robots[i].id;
    rp.lost = !seen;
    const double age_s = now_s - t.last_seen_s;
    if (seen)
      rp.quality = t.quality;
    else
      rp.quality = t.ever_seen ? t.quality * std::clamp(1.0 - age_s / cfg.tracking.lost_after_s, 0.0, 1.0) : 0.0;
    rp.x_m = t.pose.x_m;
    rp.y_m = t.pose.y_m;
    rp.heading_rad = t.pose.heading_rad;
    return rp;
  }

  bool plausible(const Track& t, const Pose2& p, double now_s) const {
    if (!t.active) return true;
    const double dt = std::max(0.0, now_s - t.last_seen_s);
    const double dist = std::hypot(p.x_m - t.pose.x_m, p.y_m - t.pose.y_m);
    const double turn = std::abs(wrap_angle(p.heading_rad - t.pose.heading_rad));
    return dist <= cfg.tracking.max_speed_mps * dt + cfg.tracking.jump_margin_m &&
           turn <= cfg.tracking.max_turn_rate_radps * dt + cfg.tracking.jump_margin_rad;
  }

  Pose2 predict(const Track& t, double now_s) const {
    const double dt = now_s - t.last_seen_s;
    return {t.pose.x_m + t.vx_mps * dt, t.pose.y_m + t.vy_mps * dt, wrap_angle(t.pose.heading_rad + t.w_radps * dt)};
  }

  // Full-resolution search for robot `robot` in `roi`: every front/back blob pair that fits.
  void search_window(const cv::Mat& bgr, std::size_t robot, cv::Rect roi, double ppm, double now_s,
                     std::vector<Candidate>& out) {
    roi &= image_rect();
    if (roi.width < 4 || roi.height < 4) return;
    windows.push_back(roi);
    ++stats.window_searches;
    cv::cvtColor(bgr(roi), hsv, cv::COLOR_BGR2HSV);
    const double expected_area = kPi * tag_radius_m * tag_radius_m * ppm * ppm;
    std::vector<Blob> fronts;
    std::vector<Blob> backs;
    const auto& r = cfg.robots[robot];
    const cv::Mat bgr_roi = bgr(roi);
    blobs(hsv, roi, cfg.color(r.front), expected_area, 1.0, fronts, bgr_roi);
    blobs(hsv, roi, cfg.color(r.back), expected_area, 1.0, backs, bgr_roi);
    for (const auto& f : fronts)
      for (const auto& b : backs)
        if (auto c = pair(robot, f, b)) {
          if (!plausible(tracks[robot], c->pose, now_s)) {
            ++stats.rejected_jumps;
            continue;
          }
          if (tracks[robot].active) {
            const Pose2 p = predict(tracks[robot], now_s);
            c->score += std::hypot(c->pose.x_m - p.x_m, c->pose.y_m - p.y_m) / cfg.tags.spacing_m;
          }
          out.push_back(*c);
        }
  }

  cv::Rect window_around(const std::vector<cv::Point2d>& px, double margin_px) const {
    double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
    for (const auto& p : px) {
      x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
    }
    return cv::Rect(
        cv::Point(static_cast<int>(std::floor(x0 - margin_px)), static_cast<int>(std::floor(y0 - margin_px))),
        cv::Point(static_cast<int>(std::ceil(x1 + margin_px)) + 1, static_cast<int>(std::ceil(y1 + margin_px)) + 1));
  }

  // The tags already given to a robot in this frame, by tracking or acquisition: a blob serves at most
  // one robot (DESIGN.md section 9, "Identity from colour tags"). Two tags are at least a tag's diameter
  // apart, so a centroid within a quarter of it (the same blob refined in another window) is the same tag.
  std::vector<cv::Point2d> used_px;
  double same_tag_px = 1.0;
  bool is_used(const cv::Point2d& p) const {
    return std::any_of(used_px.begin(), used_px.end(),
                       [&](const cv::Point2d& u) { return cv::norm(u - p) < same_tag_px; });
  }

  // Greedy assignment, best score first: each robot at most once, each blob at most once across the frame.
  void assign(std::vector<Candidate>& cands, std::vector<std::optional<Candidate>>& found) {
    std::stable_sort(cands.begin(), cands.end(),
                     [](const Candidate& a, const Candidate& b) { return a.score < b.score; });
    for (const auto& c : cands) {
      if (found[c.robot] || is_used(c.front_px) || is_used(c.back_px)) continue;
      found[c.robot] = c;
      used_px.push_back(c.front_px);
      used_px.push_back(c.back_px);
    }
  }

  // The whole-frame pass, on an image acquisition_scale times smaller: one mask of every saturated,
  // bright enough pixel, its outer contours, then each blob's colour by a vote of its pixels. One
  // pass for all colours, where thresholding colour by colour would cost a pass each. The mask
  // comes from max and min of B, G, R (HSV saturation is (max - min) / max, value is max), so the
  // whole image is never converted to HSV; contours instead of a labelling of the whole image.
  // Only each blob's box is converted, for the vote.
  struct CoarseBlob {
    cv::Rect box;               // in the reduced image
    cv::Point2d centroid_full;  // full-resolution image coordinates
  };
  std::map<std::string, std::vector<Blob>, std::less<>> coarse_tags;
  std::vector<CoarseBlob> coarse_obstacles;
  std::vector<const TagColor*> used_colors;
  cv::Mat coarse_mask, small_max, small_min, small_tmp, blob_mask, blob_hsv;
  std::vector<cv::Mat> small_channels;
  std::vector<std::vector<cv::Point>> small_contours;

  void coarse_pass(const cv::Mat& bgr) {
    const int s = coarse_scale;
    // OpenCV's area averaging is fast for halving only (3.7 ms for a third of a 1080p frame, 0.7
    // for a half); for other factors sample at each block's centre, which finding blobs allows.
    if (s > 1)
      cv::resize(bgr, small, cv::Size(bgr.cols / s, bgr.rows / s), 0, 0, s == 2 ? cv::INTER_AREA : cv::INTER_LINEAR);
    else
      small = bgr;
    if (used_colors.empty())
      for (const auto& [name, c] : cfg.colors) used_colors.push_back(&c);
    int sat_min = 255, val_min = 255;
    for (const auto* c : used_colors) {
      sat_min = std::min(sat_min, c->hsv.sat_min);
      val_min = std::min(val_min, c->hsv.val_min);
    }
    // saturation >= sat_min and value >= val_min: max - min >= sat_min / 255 * max, max >= val_min.
    // No opening here: at this scale a tag near the image's corners is only 4-5 px across and would
    // not survive it; the area test below removes specks, and the full-resolution window cleans up.
    cv::split(small, small_channels);
    cv::max(small_channels[0], small_channels[1], small_max);
    cv::max(small_max, small_channels[2], small_max);
    cv::min(small_channels[0], small_channels[1], small_min);
    cv::min(small_min, small_channels[2], small_min);
    cv::subtract(small_max, small_min, small_min);  // now max - min
    small_max.convertTo(small_tmp, CV_8U, sat_min / 255.0);
    cv::compare(small_min, small_tmp, coarse_mask, cv::CMP_GE);
    cv::compare(small_max, std::max(1, val_min), small_tmp, cv::CMP_GE);
    cv::bitwise_and(coarse_mask, small_tmp, coarse_mask);
    small_contours.clear();
    cv::findContours(coarse_mask, small_contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    coarse_tags.clear();
    coarse_obstacles.clear();
    const cv::Point2d centre_px(bgr.cols / 2.0, bgr.rows / 2.0);
    const double ppm = ppm_at(mapper.to_floor(centre_px, cfg.tags.height_m).value_or(Vec2(0, 0)));
    const double expected_area = kPi * tag_radius_m * tag_radius_m * ppm * ppm;
    const cv::Rect small_rect(0, 0, small.cols, small.rows);
    std::vector<int> votes(used_colors.size());
    for (std::size_t k = 0; k < small_contours.size(); ++k) {
      const cv::Rect tight = cv::boundingRect(small_contours[k]);
      // A blob's pixels fit in its box: a box too small for the smallest tag is a speck.
      if (tight.area() * static_cast<double>(s * s) < 0.15 * expected_area) continue;
      // Its box grown by 2 (the colour-by-colour split below wants the margin), in HSV.
      const cv::Rect box = cv::Rect(tight.x - 2, tight.y - 2, tight.width + 4, tight.height + 4) & small_rect;
      blob_mask.create(box.size(), CV_8U);
      blob_mask.setTo(0);
      cv::drawContours(blob_mask, small_contours, static_cast<int>(k), cv::Scalar(255), cv::FILLED, cv::LINE_8,
                       cv::noArray(), 0, -box.tl());
      cv::bitwise_and(blob_mask, coarse_mask(box), blob_mask);
      cv::cvtColor(small(box), blob_hsv, cv::COLOR_BGR2HSV);
      const cv::Moments mo = cv::moments(blob_mask, true);
      const int area = static_cast<int>(mo.m00);
      if (area <= 0) continue;
      std::fill(votes.begin(), votes.end(), 0);
      for (int y = 0; y < box.height; ++y) {
        const auto* m = blob_mask.ptr<unsigned char>(y);
        const auto* h = blob_hsv.ptr<cv::Vec3b>(y);
        for (int x = 0; x < box.width; ++x) {
          if (m[x] == 0) continue;
          for (std::size_t c = 0; c < used_colors.size(); ++c)
            votes[c] += used_colors[c]->hsv.contains(h[x][0], h[x][1], h[x][2]) ? 1 : 0;
        }
      }
      const auto best = static_cast<std::size_t>(std::max_element(votes.begin(), votes.end()) - votes.begin());
      const double full_area = area * static_cast<double>(s * s);
      const cv::Point2d centroid(box.x + mo.m10 / mo.m00, box.y + mo.m01 / mo.m00);
      bool mixed = false;      // a second colour holds a fair share of the blob: two tags run together
      bool holds_tag = false;  // an obstacle's blob with a tag's worth of another colour: a tag against it
      for (std::size_t c = 0; c < votes.size(); ++c) {
        mixed = mixed || (c != best && 7 * votes[c] >= area);
        holds_tag = holds_tag || (c != best && votes[c] * static_cast<double>(s * s) >= 0.15 * expected_area);
      }
      const TagColor& color = *used_colors[best];
      const bool obstacle = color.name == cfg.obstacles.color;
      const cv::Point2d full(centroid.x * s + 0.5 * (s - 1.0), centroid.y * s + 0.5 * (s - 1.0));
      if (obstacle) coarse_obstacles.push_back({tight, full});
      if (mixed || 2 * votes[best] < area || (full_area > 3.0 * expected_area && !obstacle) ||
          (obstacle && holds_tag)) {
        // Two tags run together at this scale (a robot near the image's corners, where distortion
        // squeezes the gap between them), or a tag partly behind an obstacle: threshold colour by
        // colour in this blob's box.
        split_by_color(box, votes, expected_area);
        continue;
      }
      if (obstacle) continue;
      // Loose bounds: the image scale falls to about 0.65 of the centre's in the corners (distortion, tilt).
      if (full_area < 0.15 * expected_area || full_area > 3.0 * expected_area) continue;
      coarse_tags[color.name].push_back({full, full_area, {}});
    }
  }

  // The tag-coloured blobs in `box` of the reduced image (blob_hsv holds its HSV), for the colours that
  // have votes there.
  void split_by_color(const cv::Rect& box, const std::vector<int>& votes, double expected_area) {
    const int s = coarse_scale;
    const cv::Rect offset(box.x * s, box.y * s, box.width * s, box.height * s);
    std::vector<Blob> parts;
    for (std::size_t c = 0; c < used_colors.size(); ++c) {
      if (votes[c] == 0 || used_colors[c]->name == cfg.obstacles.color) continue;
      blobs(blob_hsv, offset, *used_colors[c], 0.5 * expected_area, s, parts, cv::Mat(), false);
      auto& dst = coarse_tags[used_colors[c]->name];
      dst.insert(dst.end(), parts.begin(), parts.end());
    }
  }

  // Acquisition: coarse blobs of every colour a missing robot wears on the reduced image, candidate
  // pairs by spacing, each confirmed by a full-resolution window search.
  void acquire(const cv::Mat& bgr, double now_s, std::vector<std::optional<Candidate>>& found) {
    const double s = coarse_scale;
    const Vec2 mid(0, 0);
    const cv::Point2d centre_px(bgr.cols / 2.0, bgr.rows / 2.0);
    const auto centre_floor = mapper.to_floor(centre_px, cfg.tags.height_m).value_or(mid);
    const double ppm = ppm_at(centre_floor);
    const double expected_area = kPi * tag_radius_m * tag_radius_m * ppm * ppm;
    (void)expected_area;
    std::vector<Candidate> cands;
    const std::vector<Blob> none;
    const auto tags_of = [&](const std::string& name) -> const std::vector<Blob>& {
      const auto it = coarse_tags.find(name);
      return it == coarse_tags.end() ? none : it->second;
    };
    for (std::size_t i = 0; i < cfg.robots.size(); ++i) {
      if (found[i]) continue;
      const auto& r = cfg.robots[i];
      const auto& fronts = tags_of(r.front);
      const auto& backs = tags_of(r.back);
      std::vector<cv::Point2d> px;
      for (const auto& f : fronts) px.push_back(f.centroid_px);
      for (const auto& b : backs) px.push_back(b.centroid_px);
      const auto fl = mapper.to_floor(px, cfg.tags.height_m);
      for (std::size_t a = 0; a < fronts.size(); ++a) {
        for (std::size_t b = 0; b < backs.size(); ++b) {
          const auto& pf = fl[a];
          const auto& pb = fl[fronts.size() + b];
          if (!pf || !pb || is_used(fronts[a].centroid_px) || is_used(backs[b].centroid_px)) continue;
          // Coarse centroids are good to about a pixel of the reduced image: a looser spacing test.
          if (std::abs((*pf - *pb).norm() - cfg.tags.spacing_m) > 2.0 * cfg.tags.spacing_tolerance_m + s / ppm)
            continue;
          const double local_ppm = ppm_at(0.5 * (*pf + *pb));
          const double margin = (tag_radius_m + cfg.tracking.window_margin_m) * local_ppm;
          search_window(bgr, i, window_around({fronts[a].centroid_px, backs[b].centroid_px}, margin), local_ppm, now_s,
                        cands);
        }
      }
    }
    assign(cands, found);
  }

  // Obstacles (DESIGN.md section 8, "Cylindrical obstacles seen from above"). Each obstacle is a
  // cylinder standing on the floor with its top at obstacles.height_m. A ray through the
  // silhouette's boundary is tangent to the cylinder or passes through one of its rims, so the
  // smallest horizontal distance between the axis and the ray's stretch from z = h down to z = 0 is
  // the radius; (cx, cy, r) is fitted to that by Gauss-Newton. Mapping the whole outline to the top
  // plane instead pulls the centre toward the point under the camera and inflates the radius (the
  // visible wall). With walls = false (only the top wears the colour) the stretch is a point at z = h.
  // The outline is taken at full resolution in the coarse blob's box, moved half a pixel outward (a
  // binary contour runs through the boundary pixels' centres).
  std::vector<std::vector<cv::Point>> ob_contours;
  cv::Mat ob_hsv, ob_mask;

  std::optional<bus::Circle> fit_cylinder(const std::vector<cv::Point>& contour) const {
    const std::size_t n = contour.size();
    if (n < 12) return std::nullopt;
    const double h = cfg.obstacles.height_m;
    const bool walls = cfg.obstacles.walls && h > 0.0;
    cv::Point2d mid(0, 0);
    for (const auto& p : contour) mid += cv::Point2d(p.x, p.y);
    mid *= 1.0 / static_cast<double>(n);
    const cv::Size size = mapper.camera().image_size;
    std::vector<cv::Point2d> px;
    px.reserve(n);
    // A few hundred outline points pin a circle down; more only cost undistortion time.
    const std::size_t step = std::max<std::size_t>(1, n / 240);
    for (std::size_t i = 0; i < n; i += step) {
      const cv::Point& p = contour[i];
      // Points on the image's edge are where the frame cuts the silhouette, not its outline.
      if (p.x <= 0 || p.y <= 0 || p.x >= size.width - 1 || p.y >= size.height - 1) continue;
      const cv::Point& a = contour[(i + n - 2) % n];
      const cv::Point& b = contour[(i + 2) % n];
      cv::Point2d normal(b.y - a.y, -(b.x - a.x));
      const double len = std::hypot(normal.x, normal.y);
      if (len <= 0.0) continue;
      normal *= 1.0 / len;
      if (normal.dot(cv::Point2d(p.x, p.y) - mid) < 0) normal = -normal;  // the silhouette is convex
      px.push_back(cv::Point2d(p.x, p.y) + 0.5 * normal);
    }
    if (px.size() < 12) return std::nullopt;
    std::vector<cv::Point2d> rays;
    undistort_to_normalised(px, mapper.camera(), rays);
    std::vector<Vec2> a, ab;  // each ray's stretch: a + t ab, t in [0, 1]
    for (const auto& ray : rays) {
      const auto top = mapper.intersect(ray, h);
      const auto bottom = walls ? mapper.intersect(ray, 0.0) : top;
      if (!top || !bottom) continue;
      a.push_back(*top);
      ab.push_back(*bottom - *top);
    }
    if (a.size() < 12) return std::nullopt;
    Vec2 c(0, 0);
    for (const auto& p : a) c += p;
    c /= static_cast<double>(a.size());
    double r = 0.0;
    for (const auto& p : a) r += (p - c).norm();
    r /= static_cast<double>(a.size());
    std::vector<char> use(a.size(), 1);
    std::vector<double> res(a.size());
    const auto solve = [&] {
      for (int it = 0; it < 30; ++it) {
        cv::Matx33d jtj = cv::Matx33d::zeros();
        cv::Vec3d jtr(0, 0, 0);
        for (std::size_t i = 0; i < a.size(); ++i) {
          if (!use[i]) continue;
          const double l2 = ab[i].squaredNorm();
          const double t = l2 > 0.0 ? std::clamp((c - a[i]).dot(ab[i]) / l2, 0.0, 1.0) : 0.0;
          const Vec2 g = c - (a[i] + t * ab[i]);
          const double d = g.norm();
          if (d < 1e-9) continue;
          const cv::Vec3d row(g.x() / d, g.y() / d, -1.0);
          jtj += row * row.t();
          jtr += row * (d - r);
        }
        cv::Vec3d delta;
        if (!cv::solve(jtj, -jtr, delta, cv::DECOMP_CHOLESKY)) return false;
        c += Vec2(delta[0], delta[1]);
        r += delta[2];
        if (std::abs(delta[0]) + std::abs(delta[1]) + std::abs(delta[2]) < 1e-8) break;
      }
      return r > 0.0;
    };
    if (!solve()) return std::nullopt;
    // Outline points that are not the silhouette (a robot in front of the obstacle, a neighbour's
    // blob cut into the box) are far off the fit: dropped, then fitted again.
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double l2 = ab[i].squaredNorm();
      const double t = l2 > 0.0 ? std::clamp((c - a[i]).dot(ab[i]) / l2, 0.0, 1.0) : 0.0;
      res[i] = std::abs((c - (a[i] + t * ab[i])).norm() - r);
    }
    std::vector<double> sorted = res;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(sorted.size() / 2), sorted.end());
    const double ppm = mapper.pixels_per_metre(c, h);
    const double keep = std::max(3.0 * 1.4826 * sorted[sorted.size() / 2], 1.0 / ppm);
    std::size_t kept = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      use[i] = res[i] <= keep ? 1 : 0;
      kept += use[i] ? 1u : 0u;
    }
    if (kept < 12 || !solve()) return std::nullopt;
    return bus::Circle{c.x(), c.y(), r};
  }

  void find_obstacles(const cv::Mat& bgr) {
    const int s = coarse_scale;
    const TagColor& color = cfg.color(cfg.obstacles.color);
    std::vector<bus::Circle> found;
    for (const auto& blob : coarse_obstacles) {
      constexpr int kGrow = 4;  // px at full resolution: the blur beyond the coarse blob's edge
      const cv::Rect box = cv::Rect(blob.box.x * s - kGrow, blob.box.y * s - kGrow, blob.box.width * s + 2 * kGrow,
                                    blob.box.height * s + 2 * kGrow) &
                           image_rect();
      cv::cvtColor(bgr(box), ob_hsv, cv::COLOR_BGR2HSV);
      hsv_mask(ob_hsv, color.hsv, ob_mask);
      if (!kernel.empty()) cv::morphologyEx(ob_mask, ob_mask, cv::MORPH_OPEN, kernel);
      ob_contours.clear();
      cv::findContours(ob_mask, ob_contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, box.tl());
      // The outline holding the coarse blob's centroid (a neighbour may reach into the box).
      const cv::Point2f at(static_cast<float>(blob.centroid_full.x), static_cast<float>(blob.centroid_full.y));
      const std::vector<cv::Point>* best = nullptr;
      double best_area = 0.0;
      for (const auto& c : ob_contours) {
        const double area = cv::contourArea(c);
        if (cv::pointPolygonTest(c, at, false) >= 0) {
          best = &c;
          break;
        }
        if (area > best_area) best_area = area, best = &c;
      }
      if (!best) continue;
      const auto circle = fit_cylinder(*best);
      if (!circle || circle->radius_m < cfg.obstacles.min_radius_m) continue;
      found.push_back(*circle);
    }
    std::sort(found.begin(), found.end(), [](const bus::Circle& a, const bus::Circle& b) {
      return std::tie(a.x_m, a.y_m) < std::tie(b.x_m, b.y_m);
    });
    obstacles_changed_ = !obstacles_known || !same(found, obstacles);
    if (obstacles_changed_) obstacles = found;
    obstacles_known = true;
  }
  bool obstacles_changed_ = false;

  bool same(const std::vector<bus::Circle>& a, const std::vector<bus::Circle>& b) const {
    if (a.size() != b.size()) return false;
    for (const auto& x : a) {
      const bool matched = std::any_of(b.begin(), b.end(), [&](const bus::Circle& y) {
        return std::hypot(x.x_m - y.x_m, x.y_m - y.y_m) <= cfg.obstacles.change_m &&
               std::abs(x.radius_m - y.radius_m) <= cfg.obstacles.change_m;
      });
      if (!matched) return false;
    }
    return true;
  }

  void detect_aruco(const cv::Mat& bgr, double now_s, std::vector<std::optional<Candidate>>& found) {
    std::vector<int> ids;
    std::vector<std::vector<cv::Point2f>> corners;
    cv::aruco::detectMarkers(bgr, dictionary, corners, ids, aruco_params);
    windows.push_back(image_rect());
    for (std::size_t k = 0; k < ids.size(); ++k) {
      for (std::size_t i = 0; i < cfg.robots.size(); ++i) {
        if (cfg.robots[i].aruco_id != ids[k]) continue;
        std::vector<cv::Point2d> px(corners[k].begin(), corners[k].end());
        const auto fl = mapper.to_floor(px, cfg.tags.height_m);
        if (!fl[0] || !fl[1] || !fl[2] || !fl[3]) continue;
        // Corners: top-left, top-right, bottom-right, bottom-left; the marker's x axis is the heading.
        // All four edges: the two along x, and the two along y turned by -90 degrees (y = x turned +90).
        const auto turn_cw = [](const Vec2& v) { return Vec2(v.y(), -v.x()); };
        const Vec2 x_axis = (*fl[1] - *fl[0]) + (*fl[2] - *fl[3]) + turn_cw(*fl[0] - *fl[3]) + turn_cw(*fl[1] - *fl[2]);
        const Vec2 centre = 0.25 * (*fl[0] + *fl[1] + *fl[2] + *fl[3]);
        Candidate c;
        c.robot = i;
        c.pose.heading_rad = wrap_angle(std::atan2(x_axis.y(), x_axis.x()) + cfg.tags.angle_offset_rad);
        const Vec2 axle = centre - cfg.tags.center_ahead_m * unit(c.pose.heading_rad);
        c.pose.x_m = axle.x();
        c.pose.y_m = axle.y();
        const double side = 0.25 * ((*fl[1] - *fl[0]).norm() + (*fl[2] - *fl[1]).norm() + (*fl[3] - *fl[2]).norm() +
                                    (*fl[0] - *fl[3]).norm());
        c.quality = std::clamp(1.0 - std::abs(side - cfg.tags.aruco_size_m) / (0.2 * cfg.tags.aruco_size_m), 0.0, 1.0);
        for (const auto& corner : px) c.border_px = std::min(c.border_px, border_distance(corner));
        if (!plausible(tracks[i], c.pose, now_s)) {
          ++stats.rejected_jumps;
          continue;
        }
        found[i] = c;
      }
    }
  }

  // A frame of another size or type: nothing searched, nothing updated; every robot reported from
  // its track as an undetected one would be (a window clipped to the calibration's size would
  // otherwise lie outside this frame).
  FrameResult refuse(double now_s) {
    ++stats.refused_frames;
    FrameResult out;
    out.camera_id = static_cast<std::uint16_t>(cfg.camera.id);
    out.frame_seq = seq;
    out.capture_time_s = now_s;
    out.refused = true;
    for (std::size_t i = 0; i < cfg.robots.size(); ++i) out.poses.push_back(published(i, now_s, false));
    out.obstacles = obstacles;
    return out;
  }

  FrameResult process(const cv::Mat& bgr, double now_s) {
    if (bgr.size() != mapper.camera().image_size || bgr.type() != CV_8UC3) return refuse(now_s);
    const auto t0 = std::chrono::steady_clock::now();
    FrameResult out;
    out.camera_id = static_cast<std::uint16_t>(cfg.camera.id);
    out.frame_seq = ++seq;
    out.capture_time_s = now_s;
    windows.clear();
    used_px.clear();
    ++stats.frames;
    const std::size_t n = cfg.robots.size();
    std::vector<std::optional<Candidate>> found(n);

    // Tracks unseen for longer than lost_after_s are dropped before searching: no window, no gate.
    bool dropped_now = false;
    for (auto& t : tracks) {
      if (t.active && now_s - t.last_seen_s > cfg.tracking.lost_after_s) {
        t.active = false;
        dropped_now = true;
        ++stats.tracks_dropped;
      }
    }
    bool full = false;
    if (cfg.tags.kind == TagKind::aruco) {
      detect_aruco(bgr, now_s, found);
      full = true;
    } else {
      // Tracking: a window around each robot's predicted tags.
      if (!always_full) {
        std::vector<Candidate> cands;
        for (std::size_t i = 0; i < n; ++i) {
          auto& t = tracks[i];
          if (!t.active) continue;
          const Pose2 p = predict(t, now_s);
          const Vec2 centre = p.position() + cfg.tags.center_ahead_m * unit(p.heading_rad);
          const Vec2 along = 0.5 * cfg.tags.spacing_m * unit(p.heading_rad - cfg.tags.angle_offset_rad);
          const cv::Point3d tags3[2] = {{centre.x() + along.x(), centre.y() + along.y(), cfg.tags.height_m},
                                        {centre.x() - along.x(), centre.y() - along.y(), cfg.tags.height_m}};
          const auto px = mapper.to_pixels(tags3);
          const double dt = std::max(0.0, now_s - t.last_seen_s);
          // Room for the tag, the prediction's error (a fraction of the distance it could travel) and a margin.
          const double margin_m = tag_radius_m + cfg.tracking.window_margin_m + 0.5 * cfg.tracking.max_speed_mps * dt;
          search_window(bgr, i, window_around(px, margin_m * t.ppm), t.ppm, now_s, cands);
        }
        assign(cands, found);
      }
      bool missing = false;
      bool tracked_missing = false;  // a robot with a track fell out of its window: look at once
      for (std::size_t i = 0; i < n; ++i) {
        missing = missing || !found[i];
        tracked_missing = tracked_missing || (!found[i] && tracks[i].active);
      }
      const bool obstacles_due =
          !cfg.obstacles.color.empty() &&
          (!obstacles_known || seq - last_obstacle_seq >= static_cast<std::uint64_t>(cfg.obstacles.period_frames));
      const bool search_due =
          missing && (always_full || last_full_seq == 0 || tracked_missing || dropped_now ||
                      seq - last_full_seq >= static_cast<std::uint64_t>(cfg.tracking.reacquire_period_frames));
      if (search_due || obstacles_due || always_full) coarse_pass(bgr);
      if (search_due || always_full) {
        acquire(bgr, now_s, found);
        last_full_seq = seq;
        full = true;
      }
      obstacles_changed_ = false;
      if (obstacles_due) {
        find_obstacles(bgr);
        last_obstacle_seq = seq;
      }
    }
    if (full) ++stats.full_frame_searches;

    // Tracker update.
    out.poses.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
      auto& t = tracks[i];
      if (found[i]) {
        const Pose2& p = found[i]->pose;
        const double dt = now_s - t.last_seen_s;
        if (t.active && dt > 1e-6) {
          const double a = cfg.tracking.velocity_smoothing;
          t.vx_mps = a * (p.x_m - t.pose.x_m) / dt + (1 - a) * t.vx_mps;
          t.vy_mps = a * (p.y_m - t.pose.y_m) / dt + (1 - a) * t.vy_mps;
          t.w_radps = a * wrap_angle(p.heading_rad - t.pose.heading_rad) / dt + (1 - a) * t.w_radps;
        } else {
          t.vx_mps = t.vy_mps = t.w_radps = 0.0;
        }
        if (!t.active || t.ppm <= 0.0) t.ppm = ppm_at(p.position());
        t.pose = p;
        t.active = t.ever_seen = true;
        t.last_seen_s = now_s;
        t.quality = found[i]->quality * border_fade(found[i]->border_px);
        ++stats.detections;
      }
      out.poses.push_back(published(i, now_s, found[i].has_value()));
    }
    out.obstacles = obstacles;
    out.obstacles_changed = obstacles_changed_;
    out.full_frame_search = full;
    out.process_time_s = seconds_since(t0);
    return out;
  }
};

Pipeline::Pipeline(const CameraModel& camera, const FloorFrame& floor, const VisionConfig& config)
    : impl_(std::make_unique<Impl>(camera, floor, config)) {}
Pipeline::~Pipeline() = default;
Pipeline::Pipeline(Pipeline&&) noexcept = default;
Pipeline& Pipeline::operator=(Pipeline&&) noexcept = default;

FrameResult Pipeline::process(const cv::Mat& bgr, double capture_time_s) { return impl_->process(bgr, capture_time_s); }
void Pipeline::set_always_full_frame(bool on) { impl_->always_full = on; }
void Pipeline::reset() {
  for (auto& t : impl_->tracks) t.active = false;
  impl_->last_full_seq = 0;
}
const PipelineStats& Pipeline::stats() const { return impl_->stats; }
const FloorMapper& Pipeline::mapper() const { return impl_->mapper; }
const VisionConfig& Pipeline::config() const { return impl_->cfg; }
const std::vector<cv::Rect>& Pipeline::last_windows() const { return impl_->windows; }

}  // namespace jetswarm::vision
