// Wheel calibration from the overhead camera (issue 10, docs/HARDWARE.md "Calibrating the wheels with the
// camera"): a short programme of spins in place and straight runs at several duties inside a small area,
// and a least-squares fit of each wheel's gain, dead band and top speed and of the wheel separation.
//
// Model (what drivers::duty_for_speed inverts): wheel speed = sign(u) gain (|u| - dead_band) for |u| above
// the dead band, else 0; body v = (V_L + V_R) / 2, w = (V_R - V_L) / (2 r) (DESIGN §3).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "jetswarm/drivers/wheel_drive.hpp"
#include "jetswarm/geometry.hpp"

namespace jetswarm::calibration {

/// One camera pose of the robot, stamped with its capture time on the rig's clock.
struct PoseSample {
  double capture_time_s = 0.0;
  Pose2 pose;
};

/// What the programme drives. swarm-fw calibrate implements it over the bus (real or sim board); the
/// tests implement it with the simulator's World on a simulated clock.
class Rig {
 public:
  virtual ~Rig() = default;
  /// Commands signed duties (-1..1, positive forward) and lets `duration_s` pass. false: interrupted
  /// (Ctrl-C, e-stop, a board error): interruption() says why and the programme stops the motors.
  virtual bool drive(double left_duty, double right_duty, double duration_s) = 0;
  /// The newest camera pose of this robot, if any has arrived.
  virtual std::optional<PoseSample> newest_pose() const = 0;
  /// The clock the capture times are on.
  virtual double now_s() const = 0;
  /// Motors off; safe to call repeatedly and after an error.
  virtual void stop() = 0;
  virtual std::string interruption() const { return "interrupted"; }
};

struct ProgrammeConfig {
  std::optional<Vec2> area_center_m;  // default: where the robot starts
  double area_width_m = 1.0;          // the robot's axle centre stays inside this rectangle (world x, y)
  double area_height_m = 1.0;
  double plan_margin_m = 0.1;    // runs are planned to end this far inside the area
  double guard_margin_m = 0.02;  // the run stops (an error) when the predicted pose comes this close
  std::vector<double> spin_duties = {0.3, 0.45, 0.6, 0.8, 1.0};
  std::vector<double> straight_duties = {0.35, 0.5, 0.7, 0.9};
  int straight_runs_per_duty = 2;
  double straight_length_m = 0.6;
  double spin_window_s = 0.8;   // measured part of each spin
  double settle_s = 0.25;       // after a duty change: motor spin-up, not measured
  double pause_s = 0.15;        // wheels at zero between segments (the start pose is then exact)
  double pose_timeout_s = 0.3;  // a pose older than this while driving stops the programme
  double first_pose_timeout_s = 3.0;
  double step_s = 0.01;                   // how often the programme looks at the newest pose
  double max_duty = 1.0;                  // never command more
  double prior_half_separation_m = 0.06;  // the config's value: only to plan the first runs
  double prior_gain_mps_per_duty = 0.5;
};

/// A piece of the programme with constant duties; [window_begin_s, window_end_s] is the measured part.
struct Segment {
  std::string kind;  // "spin", "straight", "turn" (repositioning, also measured)
  double left_duty = 0.0;
  double right_duty = 0.0;
  double window_begin_s = 0.0;
  double window_end_s = 0.0;
};

/// The body motion measured over one segment's window from the poses (arc fit: heading linear in time).
struct Motion {
  double v_mps = 0.0;
  double w_radps = 0.0;
  double v_sigma_mps = 0.0;  // standard errors from the residuals
  double w_sigma_radps = 0.0;
  int samples = 0;
  bool usable = false;  // enough poses over enough time
};
Motion measure_motion(const std::vector<PoseSample>& poses, double begin_s, double end_s);

struct WheelFit {
  double gain_mps_per_duty = 0.0;
  double dead_band_duty = 0.0;
  double top_speed_mps = 0.0;  // at max_duty
  double max_duty = 1.0;       // below 1 when the wheel saturates before full duty
};

struct Fit {
  WheelFit left;
  WheelFit right;
  double half_separation_m = 0.0;
  double rms_v_residual_mps = 0.0;  // over the straight runs used
  double rms_w_residual_radps = 0.0;
  int segments_used = 0;
  bool saturated = false;  // the full-duty spins were slower than the linear model: top speeds measured
};

struct FitPrior {
  double gain_mps_per_duty = 0.5;
  double dead_band_duty = 0.05;
  double half_separation_m = 0.06;
};

/// Weighted least squares over the segments (linear in gain, gain x dead band and separation; see fit.cpp).
/// With a prior it always answers (for planning); without one it needs enough independent segments.
std::optional<Fit> fit_wheels(const std::vector<Segment>& segments, const std::vector<Motion>& motions,
                              const std::optional<FitPrior>& prior, double max_duty);

/// The predicted body motion for two duties under a fit.
Twist predicted_motion(const Fit& fit, double left_duty, double right_duty);

struct Outcome {
  bool ok = false;
  std::string error;  // why it stopped (area, stale pose, interrupted, fit failed)
  Fit fit;
  std::vector<Segment> segments;
  std::vector<Motion> motions;
  double driven_s = 0.0;  // from the first command to the last stop
  std::vector<PoseSample> poses;
};

/// Runs the programme on the rig and fits. Stops the motors on every way out.
Outcome run_calibration(Rig& rig, const ProgrammeConfig& config);

/// A wheel's calibration for the firmware: gain, dead band and max duty from the fit, the rest (trim 0,
/// stop_below_mps) from `base`.
drivers::WheelCalibration to_wheel_calibration(const WheelFit& fit, const drivers::WheelCalibration& base = {});

/// A short report for a person: the fitted numbers and the residuals.
std::string report(const Outcome& outcome);

}  // namespace jetswarm::calibration
