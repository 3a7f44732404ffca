#include "jetswarm/bus/curve.hpp"

#include <sys/stat.h>
#include <zmq.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace jetswarm::bus {

namespace {
std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

Result<std::vector<std::string>> read_keys(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Result<std::vector<std::string>>::failure(path + ": cannot open: " + std::strerror(errno));
  std::vector<std::string> keys;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string t = trim(line);
    if (t.empty() || t.front() == '#') continue;
    if (!is_z85_key(t))
      return Result<std::vector<std::string>>::failure(path + ":" + std::to_string(number) +
                                                       ": not a CURVE key (expected 40 Z85 characters, got " +
                                                       std::to_string(t.size()) + ")");
    keys.push_back(t);
  }
  return keys;
}
}  // namespace

bool is_z85_key(const std::string& key) {
  if (key.size() != 40) return false;
  std::uint8_t raw[32];
  return zmq_z85_decode(raw, key.c_str()) != nullptr;
}

Result<KeyPair> generate_keypair() {
  char pub[41];
  char sec[41];
  if (zmq_curve_keypair(pub, sec) != 0)
    return Result<KeyPair>::failure(std::string("zmq_curve_keypair failed: ") + zmq_strerror(zmq_errno()));
  return KeyPair{pub, sec};
}

Result<std::string> public_key_of(const std::string& secret_z85) {
  if (!is_z85_key(secret_z85)) return Result<std::string>::failure("not a CURVE secret key");
  char pub[41];
  if (zmq_curve_public(pub, secret_z85.c_str()) != 0)
    return Result<std::string>::failure(std::string("zmq_curve_public failed: ") + zmq_strerror(zmq_errno()));
  return std::string(pub);
}

Result<std::string> read_key_file(const std::string& path) {
  auto keys = read_keys(path);
  if (!keys) return Result<std::string>::failure(keys.error());
  if (keys->size() != 1)
    return Result<std::string>::failure(path + ": expected exactly one key, found " + std::to_string(keys->size()));
  return keys->front();
}

Result<std::vector<std::string>> read_key_list(const std::string& path) {
  auto keys = read_keys(path);
  if (keys && keys->empty()) return Result<std::vector<std::string>>::failure(path + ": no keys in the file");
  return keys;
}

Result<std::vector<std::string>> write_keypair(const std::string& prefix, const KeyPair& keys) {
  using R = Result<std::vector<std::string>>;
  const std::string pub = prefix + ".pub";
  const std::string sec = prefix + ".key";
  {
    std::ofstream out(pub, std::ios::trunc);
    out << "# jetswarm CURVE public key (Z85); give it to the broker's --allowed-clients list or to clients\n"
        << keys.public_z85 << "\n";
    if (!out) return R::failure(pub + ": cannot write: " + std::strerror(errno));
  }
  {
    // Created 0600 before any secret byte is written.
    const mode_t old = umask(077);
    std::ofstream out(sec, std::ios::trunc);
    umask(old);
    out << "# jetswarm CURVE secret key (Z85); keep it private\n" << keys.secret_z85 << "\n";
    if (!out) return R::failure(sec + ": cannot write: " + std::strerror(errno));
  }
  if (chmod(sec.c_str(), 0600) != 0) return R::failure(sec + ": chmod: " + std::strerror(errno));
  return std::vector<std::string>{pub, sec};
}

}  // namespace jetswarm::bus
