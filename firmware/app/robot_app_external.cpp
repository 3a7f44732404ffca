// RobotApp's external task (a user's own controller, docs/PROTOCOL.md 4c): cmd/external enters and ends it,
// cmd/velocity steps feed it (one job of the robot host, apart from robot_app.cpp's laws and messages).
#include <algorithm>

#include "jetswarm/fw/robot_app.hpp"

namespace jetswarm::fw {

void RobotApp::on_external(const bus::ExternalCmd& cmd, double now_s) {
  // Like a formation it names its members: one that names this robot makes it a member of cmd.group; one for
  // this robot's group without it leaves it in no group (idle).
  const bool named = std::find(cmd.members.begin(), cmd.members.end(), config_.id) != cmd.members.end();
  if (!named) {
    if (in_group(cmd.group)) {
      log_->info("cmd/external {} of group '{}' leaves this robot out: in no group now (idle)", cmd.seq, cmd.group);
      leave_group();
      echoed_.external = cmd.seq;
    }
    return;
  }
  if (!in_group(cmd.group)) {
    if (group_) log_->info("group '{}' -> '{}'", *group_, cmd.group);
    leave_group();
    group_ = cmd.group;
  }
  on_group_command(cmd.group, bus::Message(cmd), now_s);  // kept as the group's newest task
}

void RobotApp::apply_external(const bus::ExternalCmd& cmd) {
  const auto key = std::make_pair(cmd.group, cmd.seq);
  if ((external_ && external_->seq == cmd.seq && external_->group == cmd.group) || external_ended_ == key) return;
  // Never entered while e-stopped (a restarted robot hears the latched word before any resume): the group's
  // task is then none, and the script asks again after the resume. Not echoed, so its sender is not told yes.
  controller_.set_leader_task(std::monostate{}, 0.0);
  have_task_ = false;
  if (estop()) {
    log_->warn("cmd/external {} of group '{}' not entered: e-stopped (send it again after the resume)", cmd.seq,
               cmd.group);
    external_ended_ = key;
    return;
  }
  control::ExternalParams p;
  p.command_timeout_s = cmd.command_timeout_s;
  p.si_offset_m = cmd.si_offset_m;
  controller_.set_external(p);
  external_ = cmd;
  velocity_.reset();
  echoed_.external = cmd.seq;
  log_->info("external task of group '{}' (seq {}): applying cmd/velocity, timeout {:.2f} s", cmd.group, cmd.seq,
             cmd.command_timeout_s);
}

void RobotApp::end_external(const char* why) {
  if (!external_) return;
  log_->info("external task of group '{}' (seq {}) ended by {}", external_->group, external_->seq, why);
  external_ended_ = std::make_pair(external_->group, external_->seq);
  external_.reset();
  velocity_.reset();
  controller_.set_external(std::nullopt);
}

void RobotApp::on_velocity(const bus::VelocityFor& step, double now_s) {
  if (!external_ || !step.entry) return;
  if (step.source != velocity_source_) {  // a new sender (or the script restarted): its seqs and clock are its own
    velocity_source_ = step.source;
    velocity_seq_ = 0;
    velocity_clock_ = ClockSync(ClockSync::Mode::estimate);
  }
  const bool reordered = step.seq <= velocity_seq_;
  const bool outlier = !reordered && !velocity_clock_.observe(step.stamp_s, now_s);
  const bool delayed =
      !reordered && !outlier && now_s - velocity_clock_.to_local(step.stamp_s) > external_->command_timeout_s;
  if (reordered || outlier || delayed) {
    if (velocity_dropped_++ % 100 == 0)
      log_->warn("cmd/velocity step {} of source {:016x} dropped: {} ({} so far)", step.seq, step.source,
                 reordered ? "not newer than the last applied"
                 : outlier ? "its stamp is off the sender's clock"
                           : "delayed beyond the command timeout",
                 velocity_dropped_);
    return;
  }
  velocity_seq_ = step.seq;
  velocity_ =
      control::ExternalCommand{step.kind == bus::VelocityKind::single_integrator, step.entry->a, step.entry->b, now_s};
}

}  // namespace jetswarm::fw
