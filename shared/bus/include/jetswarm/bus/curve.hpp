// CurveZMQ keys (libzmq's built-in CURVE): Z85 text files, 40 characters per key.
#pragma once

#include <string>
#include <vector>

#include "jetswarm/result.hpp"

namespace jetswarm::bus {

struct KeyPair {
  std::string public_z85;  // 40 characters
  std::string secret_z85;  // 40 characters
};

/// A fresh key pair (zmq_curve_keypair).
Result<KeyPair> generate_keypair();
/// The public key belonging to a secret key (zmq_curve_public).
Result<std::string> public_key_of(const std::string& secret_z85);
/// True for a well-formed 40-character Z85 key.
bool is_z85_key(const std::string& key);

/// Reads a file holding one key: blank lines and lines starting with '#' are ignored. Errors name
/// the file and the line.
Result<std::string> read_key_file(const std::string& path);
/// Reads a list of public keys, one per line ('#' comments and blank lines ignored).
Result<std::vector<std::string>> read_key_list(const std::string& path);
/// Writes PREFIX.pub and PREFIX.key (mode 0600); returns the two paths written.
Result<std::vector<std::string>> write_keypair(const std::string& prefix, const KeyPair& keys);

}  // namespace jetswarm::bus
