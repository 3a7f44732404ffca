#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

#include "jetswarm/calibration/calibration.hpp"

namespace jetswarm::calibration {

namespace {

// The integral of cos / sin of a heading that turns at w_radps, from 0 to dt: where a unit speed takes the
// robot along the arc (the exact form, so spins and straight runs use the same fit).
Vec2 arc_integral(double heading_rad, double w_radps, double dt_s) {
  const double turn = w_radps * dt_s;
  if (std::abs(turn) < 1e-6) return dt_s * unit(heading_rad + 0.5 * turn);
  return {(std::sin(heading_rad + turn) - std::sin(heading_rad)) / w_radps,
          -(std::cos(heading_rad + turn) - std::cos(heading_rad)) / w_radps};
}

double wheel_speed(const WheelFit& w, double duty) {
  const double above = std::abs(duty) - w.dead_band_duty;
  if (!(above > 0.0)) return 0.0;
  return std::copysign(std::min(w.gain_mps_per_duty * above, w.top_speed_mps), duty);
}

// The usable spins at full duty (within 5 % of max_duty), summed: the wheel speed the camera saw
// (|w| times the wheel separation) and the one the fit's top speeds predict.
struct FullDutySpins {
  double measured_mps = 0.0;
  double predicted_mps = 0.0;
};
FullDutySpins full_duty_spins(const Fit& fit, const std::vector<Segment>& segments, const std::vector<Motion>& motions,
                              double max_duty) {
  FullDutySpins spins;
  for (std::size_t i = 0; i < segments.size() && i < motions.size(); ++i) {
    const auto& s = segments[i];
    if (s.kind != "spin" || !motions[i].usable ||
        std::min(std::abs(s.left_duty), std::abs(s.right_duty)) < 0.95 * max_duty)
      continue;
    spins.measured_mps += std::abs(motions[i].w_radps) * 2.0 * fit.half_separation_m;
    spins.predicted_mps += fit.left.top_speed_mps + fit.right.top_speed_mps;
  }
  return spins;
}

}  // namespace

Motion measure_motion(const std::vector<PoseSample>& poses, double begin_s, double end_s) {
  std::vector<PoseSample> in;
  for (const auto& p : poses)
    if (p.capture_time_s >= begin_s && p.capture_time_s <= end_s) in.push_back(p);
  Motion m;
  m.samples = static_cast<int>(in.size());
  if (in.size() < 6 || in.back().capture_time_s - in.front().capture_time_s < 0.2) return m;
  const double n = static_cast<double>(in.size());
  // Heading unwrapped from frame to frame (a spin turns well under pi per frame at 30 Hz), then linear in t.
  std::vector<double> heading(in.size());
  heading[0] = in[0].pose.heading_rad;
  for (std::size_t k = 1; k < in.size(); ++k)
    heading[k] = heading[k - 1] + wrap_angle(in[k].pose.heading_rad - in[k - 1].pose.heading_rad);
  double t_mean = 0.0, h_mean = 0.0;
  for (std::size_t k = 0; k < in.size(); ++k) {
    t_mean += in[k].capture_time_s / n;
    h_mean += heading[k] / n;
  }
  double s_tt = 0.0, s_th = 0.0;
  for (std::size_t k = 0; k < in.size(); ++k) {
    const double dt = in[k].capture_time_s - t_mean;
    s_tt += dt * dt;
    s_th += dt * (heading[k] - h_mean);
  }
  m.w_radps = s_th / s_tt;
  double h_res2 = 0.0;
  for (std::size_t k = 0; k < in.size(); ++k) {
    const double r = heading[k] - h_mean - m.w_radps * (in[k].capture_time_s - t_mean);
    h_res2 += r * r;
  }
  m.w_sigma_radps = std::sqrt(h_res2 / (n - 2.0) / s_tt);

  // Positions: p_k = p0 + v F(t_k) with F the arc integral of the fitted heading; v by least squares.
  std::vector<Vec2> f(in.size());
  Vec2 f_mean = Vec2::Zero(), p_mean = Vec2::Zero();
  for (std::size_t k = 0; k < in.size(); ++k) {
    f[k] = arc_integral(h_mean, m.w_radps, in[k].capture_time_s - t_mean);
    f_mean += f[k] / n;
    p_mean += in[k].pose.position() / n;
  }
  double s_ff = 0.0, s_fp = 0.0;
  for (std::size_t k = 0; k < in.size(); ++k) {
    s_ff += (f[k] - f_mean).squaredNorm();
    s_fp += (f[k] - f_mean).dot(in[k].pose.position() - p_mean);
  }
  if (!(s_ff > 1e-12)) return m;
  m.v_mps = s_fp / s_ff;
  double p_res2 = 0.0;
  for (std::size_t k = 0; k < in.size(); ++k)
    p_res2 += ((in[k].pose.position() - p_mean) - m.v_mps * (f[k] - f_mean)).squaredNorm();
  m.v_sigma_mps = std::sqrt(p_res2 / (2.0 * n - 3.0) / s_ff);
  m.usable = std::isfinite(m.v_mps) && std::isfinite(m.w_radps);
  return m;
}

Twist predicted_motion(const Fit& fit, double left_duty, double right_duty) {
  return {0.5 * (wheel_speed(fit.left, left_duty) + wheel_speed(fit.right, right_duty)),
          (wheel_speed(fit.right, right_duty) - wheel_speed(fit.left, left_duty)) / (2.0 * fit.half_separation_m)};
}

// Unknowns p = [a_L, c_L, a_R, c_R, b]: wheel speed V = sign(u) (a |u| - c) with a the gain and c = a x dead
// band, b the full wheel separation. Each segment gives two equations, linear in p:
//   (V_L + V_R) / 2 = v          and          V_R - V_L - b w = 0,
// weighted by their standard errors. A linear problem: no start values, no iterations beyond choosing
// which segments are above both dead bands.
std::optional<Fit> fit_wheels(const std::vector<Segment>& segments, const std::vector<Motion>& motions,
                              const std::optional<FitPrior>& prior, double max_duty) {
  Fit fit;
  const FitPrior start = prior.value_or(FitPrior{});
  fit.left = fit.right = {start.gain_mps_per_duty, start.dead_band_duty, 1e9, max_duty};
  fit.half_separation_m = start.half_separation_m;
  bool exclude_full_duty = false;
  bool fitted = false;
  for (int pass = 0; pass < 4; ++pass) {
    std::vector<std::size_t> used;
    for (std::size_t i = 0; i < segments.size() && i < motions.size(); ++i) {
      const auto& s = segments[i];
      if (!motions[i].usable) continue;
      // A wheel at or just above its dead band does not follow the linear model (it may stall).
      if (std::abs(s.left_duty) < fit.left.dead_band_duty + 0.03) continue;
      if (std::abs(s.right_duty) < fit.right.dead_band_duty + 0.03) continue;
      if (exclude_full_duty && std::max(std::abs(s.left_duty), std::abs(s.right_duty)) >= 0.95 * max_duty) continue;
      used.push_back(i);
    }
    const int rows = static_cast<int>(2 * used.size()) + (prior ? 5 : 0);
    if (rows < 5) return std::nullopt;
    Eigen::MatrixXd a = Eigen::MatrixXd::Zero(rows, 5);
    Eigen::VectorXd y = Eigen::VectorXd::Zero(rows);
    int row = 0;
    for (const std::size_t i : used) {
      const auto& s = segments[i];
      const auto& m = motions[i];
      const double sl = s.left_duty < 0.0 ? -1.0 : 1.0, ml = std::abs(s.left_duty);
      const double sr = s.right_duty < 0.0 ? -1.0 : 1.0, mr = std::abs(s.right_duty);
      // Floors keep one lucky segment with tiny residuals from dominating (5 mm camera noise: ~0.1 mm/s).
      const double wv = 1.0 / std::max(m.v_sigma_mps, 1e-4);
      const double ww = 1.0 / (2.0 * fit.half_separation_m * std::max(m.w_sigma_radps, 1e-3));
      a.row(row) << 0.5 * sl * ml * wv, -0.5 * sl * wv, 0.5 * sr * mr * wv, -0.5 * sr * wv, 0.0;
      y(row++) = m.v_mps * wv;
      a.row(row) << -sl * ml * ww, sl * ww, sr * mr * ww, -sr * ww, -m.w_radps * ww;
      y(row++) = 0.0;
    }
    if (prior) {  // weak: a few mm/s of data outweigh it
      const double wg = 1.0 / 0.2, wc = 1.0 / 0.05, wb = 1.0 / 0.02;
      a(row, 0) = wg;
      y(row++) = prior->gain_mps_per_duty * wg;
      a(row, 1) = wc;
      y(row++) = prior->gain_mps_per_duty * prior->dead_band_duty * wc;
      a(row, 2) = wg;
      y(row++) = prior->gain_mps_per_duty * wg;
      a(row, 3) = wc;
      y(row++) = prior->gain_mps_per_duty * prior->dead_band_duty * wc;
      a(row, 4) = wb;
      y(row++) = 2.0 * prior->half_separation_m * wb;
    }
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
    if (qr.rank() < 5) return std::nullopt;
    const Eigen::VectorXd p = qr.solve(y);
    if (!(p(0) > 0.0 && p(2) > 0.0 && p(4) > 0.0) || !p.allFinite()) return std::nullopt;
    fit.left = {p(0), std::max(0.0, p(1) / p(0)), 0.0, max_duty};
    fit.right = {p(2), std::max(0.0, p(3) / p(2)), 0.0, max_duty};
    fit.half_separation_m = 0.5 * p(4);
    fit.left.top_speed_mps = fit.left.gain_mps_per_duty * (max_duty - fit.left.dead_band_duty);
    fit.right.top_speed_mps = fit.right.gain_mps_per_duty * (max_duty - fit.right.dead_band_duty);
    fit.segments_used = static_cast<int>(used.size());
    fitted = true;

    // Residuals, unweighted, in the units of v and w.
    // The speed residual over the straight runs only: a spin's v (its centre drifting by millimetres) is
    // mostly camera noise and has little weight in the fit.
    double sv = 0.0, sw = 0.0;
    int nv = 0;
    for (const std::size_t i : used) {
      const Twist t = predicted_motion(fit, segments[i].left_duty, segments[i].right_duty);
      if (segments[i].kind == "straight") {
        sv += std::pow(t.v_mps - motions[i].v_mps, 2);
        ++nv;
      }
      sw += std::pow(t.w_radps - motions[i].w_radps, 2);
    }
    fit.rms_v_residual_mps = nv == 0 ? 0.0 : std::sqrt(sv / nv);
    fit.rms_w_residual_radps = used.empty() ? 0.0 : std::sqrt(sw / static_cast<double>(used.size()));

    // Top speed: a full-duty spin turning slower than the linear model predicts means the motors saturate
    // (or the battery sags) before full duty; fit without those and take the top speed from them.
    if (!exclude_full_duty) {
      const auto spins = full_duty_spins(fit, segments, motions, max_duty);
      if (spins.predicted_mps > 0.0 && spins.measured_mps < 0.97 * spins.predicted_mps) {
        exclude_full_duty = true;
        fit.saturated = true;
      }
    }
  }
  if (!fitted) return std::nullopt;
  if (fit.saturated) {
    const auto spins = full_duty_spins(fit, segments, motions, max_duty);
    const double ratio = spins.predicted_mps > 0.0 ? std::min(1.0, spins.measured_mps / spins.predicted_mps) : 1.0;
    for (WheelFit* w : {&fit.left, &fit.right}) {
      w->top_speed_mps *= ratio;
      // The duty beyond which the wheel goes no faster: duty_for_speed clamps there.
      w->max_duty = std::min(max_duty, w->dead_band_duty + w->top_speed_mps / w->gain_mps_per_duty);
    }
  }
  return fit;
}

}  // namespace jetswarm::calibration
