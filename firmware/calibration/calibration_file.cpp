#include "jetswarm/calibration/calibration_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "jetswarm/config.hpp"

namespace jetswarm::calibration {

namespace {

constexpr std::int64_t kFormatVersion = 1;

drivers::WheelCalibration load_wheel(const ConfigNode& w, double& top_speed_mps) {
  w.allow_only({"gain_mps_per_duty", "dead_band_duty", "max_duty", "top_speed_mps", "stop_below_mps"});
  drivers::WheelCalibration c;
  c.gain_mps_per_duty = w.positive("gain_mps_per_duty");
  if (c.gain_mps_per_duty > 5.0) w.fail("gain_mps_per_duty", "above 5 m/s per duty: not a JetBot wheel");
  c.dead_band_duty = w.number("dead_band_duty");
  if (!(c.dead_band_duty >= 0.0 && c.dead_band_duty < 0.9)) w.fail("dead_band_duty", "must be in [0, 0.9)");
  c.max_duty = w.positive("max_duty", 1.0);
  if (c.max_duty > 1.0) w.fail("max_duty", "must be at most 1");
  if (c.dead_band_duty >= c.max_duty) w.fail("dead_band_duty", "must be below max_duty");
  c.stop_below_mps = w.non_negative("stop_below_mps", c.stop_below_mps);
  top_speed_mps = w.positive("top_speed_mps", drivers::max_speed_mps(c));
  if (const auto ok = drivers::check_calibration(c); !ok) w.fail("", ok.error().message);
  return c;
}

}  // namespace

std::string calibration_toml(const Fit& f, const std::string& comment) {
  std::ostringstream os;
  os.precision(6);
  std::istringstream lines(comment);
  for (std::string line; std::getline(lines, line);) os << "# " << line << "\n";
  os << "# Wheel calibration (docs/HARDWARE.md). swarm-fw run reads it; a deploy never overwrites it.\n"
     << "version = " << kFormatVersion << "\n"
     << "half_separation_m = " << f.half_separation_m << "  # effective, from the spins\n";
  auto wheel = [&](const char* name, const WheelFit& w) {
    os << "\n[" << name << "]\n"
       << "gain_mps_per_duty = " << w.gain_mps_per_duty << "\n"
       << "dead_band_duty = " << w.dead_band_duty << "\n"
       << "max_duty = " << w.max_duty << "\n"
       << "top_speed_mps = " << w.top_speed_mps << "\n";
  };
  wheel("left", f.left);
  wheel("right", f.right);
  os << "\n[fit]  # for people: how good the fit was\n"
     << "segments_used = " << f.segments_used << "\n"
     << "rms_speed_residual_mps = " << f.rms_v_residual_mps << "\n"
     << "rms_turn_residual_radps = " << f.rms_w_residual_radps << "\n"
     << "saturated = " << (f.saturated ? "true" : "false") << "\n";
  return os.str();
}

CalibrationFile parse_calibration(const std::string& text, const std::string& source_name) {
  const auto root = ConfigNode::parse_text(text, source_name);
  root.allow_only({"version", "half_separation_m", "left", "right", "fit"});
  const auto version = root.integer("version");
  if (version != kFormatVersion)
    root.fail("version", "this swarm-fw reads calibration format " + std::to_string(kFormatVersion) + ", got " +
                             std::to_string(version) + ": run swarm-fw calibrate again");
  CalibrationFile c;
  c.half_separation_m = root.positive("half_separation_m");
  if (c.half_separation_m < 0.02 || c.half_separation_m > 0.3)
    root.fail("half_separation_m", "must be between 0.02 and 0.3 m");
  c.left = load_wheel(root.table("left"), c.left_top_speed_mps);
  c.right = load_wheel(root.table("right"), c.right_top_speed_mps);
  return c;
}

CalibrationFile load_calibration_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_calibration(text.str(), path);
}

std::string write_calibration_file(const std::string& path, const std::string& text) {
  namespace fs = std::filesystem;
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return "cannot write " + tmp + ": " + std::strerror(errno);
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string e = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      return "cannot write " + tmp + ": " + e;
    }
    done += static_cast<std::size_t>(n);
  }
  // On disk before the rename: a power cut leaves the old file or the new one, never half of one.
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    return "cannot write " + tmp + ": " + std::strerror(errno);
  }
  std::error_code ec;
  if (fs::exists(path, ec)) {
    fs::copy_file(path, path + ".bak", fs::copy_options::overwrite_existing, ec);
    if (ec) {
      ::unlink(tmp.c_str());
      return "cannot keep the previous calibration as " + path + ".bak: " + ec.message();
    }
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    ::unlink(tmp.c_str());
    return "cannot rename " + tmp + " to " + path + ": " + ec.message();
  }
  return {};
}

Outcome calibrate_to_file(Rig& rig, const ProgrammeConfig& config, const std::string& path,
                          const std::string& comment) {
  Outcome out = run_calibration(rig, config);
  if (!out.ok) return out;
  if (auto problem = write_calibration_file(path, calibration_toml(out.fit, comment)); !problem.empty()) {
    out.ok = false;
    out.error = std::move(problem);
  }
  return out;
}

}  // namespace jetswarm::calibration
