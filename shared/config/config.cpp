#include "jetswarm/config.hpp"

#include <toml++/toml.h>
#include <cmath>
#include <fstream>
#include <sstream>

namespace jetswarm {

namespace {

std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date or time";
  }
}

std::optional<double> as_number(const toml::node& n) {
  if (auto f = n.value_exact<double>()) return *f;
  if (auto i = n.value_exact<std::int64_t>()) return static_cast<double>(*i);
  return std::nullopt;
}

}  // namespace

ConfigNode::ConfigNode(std::shared_ptr<const void> doc, const toml::node* node, std::string path,
                       std::shared_ptr<const std::string> file)
    : doc_(std::move(doc)), node_(node), path_(std::move(path)), file_(std::move(file)) {}

ConfigNode ConfigNode::parse_text(std::string_view text, const std::string& source_name) {
  auto file = std::make_shared<const std::string>(source_name);
  try {
    auto doc = std::make_shared<toml::table>(toml::parse(text, source_name));
    const toml::node* root = doc.get();
    return ConfigNode(std::move(doc), root, "", std::move(file));
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << source_name << ':' << e.source().begin.line << ':' << e.source().begin.column << ": " << e.description();
    throw ConfigError(os.str());
  }
}

ConfigNode ConfigNode::parse_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path + ": cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_text(text.str(), path);
}

std::string ConfigNode::key_path(std::string_view key) const {
  if (key.empty()) return path_.empty() ? std::string("(top level)") : path_;
  if (path_.empty()) return std::string(key);
  return path_ + "." + std::string(key);
}

std::string ConfigNode::location(const toml::node* n) const {
  std::ostringstream os;
  os << *file_;
  if (n != nullptr && n->source().begin.line > 0)
    os << ':' << n->source().begin.line << ':' << n->source().begin.column;
  return os.str();
}

void ConfigNode::fail(std::string_view key, const std::string& problem) const {
  const toml::node* n = key.empty() ? node_ : get(key);
  throw ConfigError(location(n != nullptr ? n : node_) + ": " + key_path(key) + ": " + problem);
}

const toml::node* ConfigNode::get(std::string_view key) const {
  const auto* t = node_->as_table();
  return t != nullptr ? t->get(key) : nullptr;
}

const toml::node* ConfigNode::require(std::string_view key) const {
  const toml::node* n = get(key);
  if (n == nullptr) fail(key, "missing (required)");
  return n;
}

bool ConfigNode::has(std::string_view key) const { return get(key) != nullptr; }

ConfigNode ConfigNode::table(std::string_view key) const {
  const toml::node* n = require(key);
  if (!n->is_table()) fail(key, "must be a table, got " + type_name(*n));
  return ConfigNode(doc_, n, key_path(key), file_);
}

std::optional<ConfigNode> ConfigNode::find_table(std::string_view key) const {
  if (!has(key)) return std::nullopt;
  return table(key);
}

std::vector<ConfigNode> ConfigNode::tables(std::string_view key) const {
  const toml::node* n = require(key);
  const auto* arr = n->as_array();
  if (arr == nullptr) fail(key, "must be an array of tables ([[" + std::string(key) + "]]), got " + type_name(*n));
  std::vector<ConfigNode> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const toml::node& el = (*arr)[i];
    const std::string p = key_path(key) + "[" + std::to_string(i) + "]";
    if (!el.is_table()) throw ConfigError(location(&el) + ": " + p + ": must be a table, got " + type_name(el));
    out.push_back(ConfigNode(doc_, &el, p, file_));
  }
  return out;
}

std::vector<ConfigNode> ConfigNode::optional_tables(std::string_view key) const {
  return has(key) ? tables(key) : std::vector<ConfigNode>{};
}

double ConfigNode::number(std::string_view key) const {
  const toml::node* n = require(key);
  const auto v = as_number(*n);
  if (!v) fail(key, "must be a number, got " + type_name(*n));
  if (!std::isfinite(*v)) fail(key, "must be finite, got " + std::to_string(*v));
  return *v;
}

double ConfigNode::number(std::string_view key, double fallback) const { return has(key) ? number(key) : fallback; }

double ConfigNode::positive(std::string_view key) const {
  const double v = number(key);
  if (!(v > 0.0)) fail(key, "must be > 0, got " + std::to_string(v));
  return v;
}

double ConfigNode::positive(std::string_view key, double fallback) const { return has(key) ? positive(key) : fallback; }

double ConfigNode::non_negative(std::string_view key, double fallback) const {
  if (!has(key)) return fallback;
  const double v = number(key);
  if (v < 0.0) fail(key, "must be >= 0, got " + std::to_string(v));
  return v;
}

std::vector<double> ConfigNode::numbers(std::string_view key, std::size_t count) const {
  const toml::node* n = require(key);
  const auto* arr = n->as_array();
  if (arr == nullptr) fail(key, "must be an array of " + std::to_string(count) + " numbers, got " + type_name(*n));
  if (arr->size() != count)
    fail(key, "must have " + std::to_string(count) + " numbers, got " + std::to_string(arr->size()));
  std::vector<double> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const auto v = as_number((*arr)[i]);
    if (!v) fail(key, "element " + std::to_string(i) + " must be a number, got " + type_name((*arr)[i]));
    if (!std::isfinite(*v)) fail(key, "element " + std::to_string(i) + " must be finite");
    out.push_back(*v);
  }
  return out;
}

std::optional<std::vector<double>> ConfigNode::optional_numbers(std::string_view key, std::size_t count) const {
  if (!has(key)) return std::nullopt;
  return numbers(key, count);
}

std::vector<std::vector<double>> ConfigNode::number_rows(std::string_view key, std::size_t columns) const {
  const toml::node* n = require(key);
  const auto* arr = n->as_array();
  const std::string shape = "an array of [" + std::to_string(columns) + " numbers] arrays";
  if (arr == nullptr) fail(key, "must be " + shape + ", got " + type_name(*n));
  std::vector<std::vector<double>> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const auto* row = (*arr)[i].as_array();
    const std::string where = "element " + std::to_string(i);
    if (row == nullptr || row->size() != columns)
      fail(key, where + " must be an array of " + std::to_string(columns) + " numbers");
    std::vector<double> r;
    for (std::size_t j = 0; j < columns; ++j) {
      const auto v = as_number((*row)[j]);
      if (!v || !std::isfinite(*v)) fail(key, where + " must hold finite numbers");
      r.push_back(*v);
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::int64_t ConfigNode::integer(std::string_view key) const {
  const toml::node* n = require(key);
  const auto v = n->value_exact<std::int64_t>();
  if (!v) fail(key, "must be an integer, got " + type_name(*n));
  return *v;
}

std::int64_t ConfigNode::integer(std::string_view key, std::int64_t fallback) const {
  return has(key) ? integer(key) : fallback;
}

std::vector<std::int64_t> ConfigNode::integers(std::string_view key) const {
  const toml::node* n = require(key);
  const auto* arr = n->as_array();
  if (arr == nullptr) fail(key, "must be an array of integers, got " + type_name(*n));
  std::vector<std::int64_t> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    const auto v = (*arr)[i].value_exact<std::int64_t>();
    if (!v) fail(key, "element " + std::to_string(i) + " must be an integer, got " + type_name((*arr)[i]));
    out.push_back(*v);
  }
  return out;
}

bool ConfigNode::boolean(std::string_view key, bool fallback) const {
  if (!has(key)) return fallback;
  const toml::node* n = get(key);
  const auto v = n->value_exact<bool>();
  if (!v) fail(key, "must be true or false, got " + type_name(*n));
  return *v;
}

std::string ConfigNode::string(std::string_view key) const {
  const toml::node* n = require(key);
  const auto v = n->value_exact<std::string>();
  if (!v) fail(key, "must be a string, got " + type_name(*n));
  return *v;
}

std::string ConfigNode::string(std::string_view key, const std::string& fallback) const {
  return has(key) ? string(key) : fallback;
}

void ConfigNode::allow_only(std::initializer_list<std::string_view> allowed) const {
  allow_only(std::span<const std::string_view>(allowed.begin(), allowed.size()));
}

void ConfigNode::allow_only(std::span<const std::string_view> allowed) const {
  const auto* t = node_->as_table();
  if (t == nullptr) return;
  for (const auto& [k, v] : *t) {
    bool ok = false;
    for (auto a : allowed) ok = ok || (k.str() == a);
    if (!ok) {
      std::string list;
      for (auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      throw ConfigError(location(&v) + ": " + key_path(k.str()) + ": unknown key (expected one of: " + list + ")");
    }
  }
}

}  // namespace jetswarm
