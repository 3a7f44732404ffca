#include "jetswarm/fw/run_config.hpp"

#include <fmt/format.h>

#include "jetswarm/bus/curve.hpp"
#include "jetswarm/config.hpp"
#include "jetswarm/model/control_config.hpp"

namespace jetswarm::fw {

namespace {

std::optional<bus::CurveClientKeys> load_curve(const ConfigNode& b) {
  if (!b.has("curve_secret_key_file")) return std::nullopt;
  bus::CurveClientKeys keys;
  const auto secret = bus::read_key_file(b.string("curve_secret_key_file"));
  if (!secret) b.fail("curve_secret_key_file", secret.error().message);
  keys.secret_z85 = secret.value();
  const auto pub = bus::public_key_of(keys.secret_z85);
  if (!pub) b.fail("curve_secret_key_file", pub.error().message);
  keys.public_z85 = pub.value();
  const auto server = bus::read_key_file(b.string("curve_server_public_key_file"));
  if (!server) b.fail("curve_server_public_key_file", server.error().message);
  keys.server_public_z85 = server.value();
  return keys;
}

RunConfig from_root(const ConfigNode& root) {
  // No [formation]: the operator sets formations on the bus (swarmctl formation); the formation gains
  // are [control] keys. A table nothing reads must not be accepted as if it did something.
  root.allow_only({"robot", "bus", "control", "leader", "safety", "board"});
  RunConfig c;
  const ConfigNode r = root.table("robot");
  r.allow_only({"id", "clock", "calibration"});
  c.calibration_path = r.string("calibration", "");
  const auto id = r.integer("id");
  if (id < 0 || id > 65535) r.fail("id", "robot ids are 0..65535, got " + std::to_string(id));
  c.app.id = static_cast<int>(id);
  const std::string clock = r.string("clock", "shared");
  if (clock != "shared" && clock != "estimate")
    r.fail("clock", "must be \"shared\" (one host) or \"estimate\" (camera PC's clock estimated from the stream)");
  c.app.clock = clock == "estimate" ? ClockSync::Mode::estimate : ClockSync::Mode::shared;

  if (const auto b = root.find_table("bus")) {
    b->allow_only({"frontend", "backend", "wheels_endpoint", "curve_secret_key_file", "curve_server_public_key_file"});
    c.frontend = b->string("frontend", c.frontend);
    c.backend = b->string("backend", c.backend);
    c.wheels_endpoint = b->string("wheels_endpoint", "");
    c.curve = load_curve(*b);
  }
  for (const auto table : model::robot_tables())
    if (const auto t = root.find_table(table)) model::load_table(*t, model::File::robot, table, c.app.control);
  if (const auto b = root.find_table("board")) c.board = load_board_config(*b);
  return c;
}

std::string toml_string(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}

}  // namespace

RunConfig load_run_config(const std::string& path) { return from_root(ConfigNode::parse_file(path)); }

RunConfig parse_run_config(std::string_view text, const std::string& source_name) {
  return from_root(ConfigNode::parse_text(text, source_name));
}

std::string write_run_config_toml(const RunConfig& config, std::string_view comment) {
  const RunConfig& c = config;
  std::string out;
  if (!comment.empty()) out += fmt::format("# {}\n", comment);
  out += fmt::format("[robot]\nid = {}\nclock = {}\n", c.app.id,
                     toml_string(c.app.clock == ClockSync::Mode::estimate ? "estimate" : "shared"));
  if (!c.calibration_path.empty()) out += fmt::format("calibration = {}\n", toml_string(c.calibration_path));
  out += fmt::format("\n[bus]\nfrontend = {}\nbackend = {}\n", toml_string(c.frontend), toml_string(c.backend));
  if (!c.wheels_endpoint.empty()) out += fmt::format("wheels_endpoint = {}\n", toml_string(c.wheels_endpoint));
  out += fmt::format("\n[board]\ntype = {}\nbus = {}\n", toml_string(board_kind_name(c.board.kind)), c.board.bus);
  if (c.board.address) out += fmt::format("address = {}\n", *c.board.address);
  for (const auto table : model::robot_tables()) out += "\n" + model::write_robot_table(table, c.app.control);
  return out;
}

}  // namespace jetswarm::fw
