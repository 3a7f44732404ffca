// Reading TOML configuration with errors that name the file, the line, the key and what was wrong.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace toml {
inline namespace v3 {
class node;
}
}  // namespace toml

namespace jetswarm {

/// Thrown by ConfigNode accessors; what() reads "FILE:LINE:COL: KEY: problem". Catch it at the edge
/// (the loader or main) and turn it into an error value or a message and a non-zero exit.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A view of one table (or array element) of a parsed TOML document, with its key path for errors.
class ConfigNode {
 public:
  /// Parses a file; throws ConfigError naming the file, line and column on a syntax error.
  static ConfigNode parse_file(const std::string& path);
  /// Parses text (tests, embedded defaults); `source_name` stands in for the file name in errors.
  static ConfigNode parse_text(std::string_view text, const std::string& source_name);

  bool has(std::string_view key) const;
  ConfigNode table(std::string_view key) const;                      // required sub-table
  std::optional<ConfigNode> find_table(std::string_view key) const;  // optional sub-table
  std::vector<ConfigNode> tables(std::string_view key) const;        // array of tables ([[key]])
  std::vector<ConfigNode> optional_tables(std::string_view key) const;

  double number(std::string_view key) const;  // required, finite
  double number(std::string_view key, double fallback) const;
  double positive(std::string_view key) const;  // required, > 0
  double positive(std::string_view key, double fallback) const;
  double non_negative(std::string_view key, double fallback) const;
  std::vector<double> numbers(std::string_view key, std::size_t count) const;  // fixed-size array
  std::optional<std::vector<double>> optional_numbers(std::string_view key, std::size_t count) const;
  /// An array of fixed-size number arrays, e.g. waypoints = [[0, 0], [1, 0.5]].
  std::vector<std::vector<double>> number_rows(std::string_view key, std::size_t columns) const;
  std::int64_t integer(std::string_view key) const;
  std::int64_t integer(std::string_view key, std::int64_t fallback) const;
  std::vector<std::int64_t> integers(std::string_view key) const;
  bool boolean(std::string_view key, bool fallback) const;
  std::string string(std::string_view key) const;
  std::string string(std::string_view key, const std::string& fallback) const;

  /// Every key present that is not in `allowed` is an error: a typo must not silently fall back to a default.
  void allow_only(std::initializer_list<std::string_view> allowed) const;
  void allow_only(std::span<const std::string_view> allowed) const;

  /// Throws ConfigError located at `key` (or at this table when key is empty).
  [[noreturn]] void fail(std::string_view key, const std::string& problem) const;

  const std::string& path() const { return path_; }

 private:
  ConfigNode(std::shared_ptr<const void> doc, const toml::node* node, std::string path,
             std::shared_ptr<const std::string> file);
  const toml::node* get(std::string_view key) const;
  const toml::node* require(std::string_view key) const;
  std::string key_path(std::string_view key) const;
  std::string location(const toml::node* n) const;

  std::shared_ptr<const void> doc_;  // keeps the parsed document alive
  const toml::node* node_;
  std::string path_;
  std::shared_ptr<const std::string> file_;
};

}  // namespace jetswarm
