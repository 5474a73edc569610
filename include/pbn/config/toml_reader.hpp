#pragma once
// pbn's strict TOML reader, the configuration layer's one parser: every access names
// "table.key"; unknown keys, wrong types and values out of range are ConfigErrors
// "FILE:LINE:COL: KEY ... allowed [lo, hi]". Scenario files (config/scenario.cpp) and bench
// configurations (bench/bench_config.cpp) both read through it. Not for the real-time path.

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "pbn/config/config_error.hpp"

namespace pbn::config {

/// A configuration file's text and its folder (relative paths inside it resolve against that).
struct ConfigFile {
  std::string text, dir;
};
/// The largest configuration file read (a scenario with a hull of thousands of points is < 1 MiB).
inline constexpr std::uintmax_t kMaxConfigFileBytes = 4u << 20;
/// Reads a configuration file whole; a file that is not a regular file (a folder, a device such
/// as /dev/zero, a pipe) or that is larger than kMaxConfigFileBytes is a ConfigError naming it.
inline ConfigFile read_config_file(const std::string& file, const char* what) {
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(st)) throw ConfigError(file + ": cannot open the " + what);
  if (!std::filesystem::is_regular_file(st)) throw ConfigError(file + ": the " + what + " is not a regular file");
  const std::uintmax_t bytes = std::filesystem::file_size(file, ec);
  if (ec || bytes > kMaxConfigFileBytes)
    throw ConfigError(file + ": the " + what + " is larger than " + std::to_string(kMaxConfigFileBytes >> 20) + " MiB");
  std::ifstream in(file);
  if (!in) throw ConfigError(file + ": cannot open the " + what);
  std::stringstream ss;
  ss << in.rdbuf();
  const auto slash = file.find_last_of('/');
  return {ss.str(), slash == std::string::npos ? "." : file.substr(0, slash)};
}

/// Parses TOML text; a syntax error becomes ConfigError "NAME:LINE:COL: what".
inline toml::table parse_toml(const std::string& text, const std::string& name) {
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << name << ':' << e.source().begin.line << ':' << e.source().begin.column << ": " << e.description();
    throw ConfigError(os.str());
  }
}

// Reads one TOML document strictly. Every access names "table.key"; unknown keys are errors.
class Reader {
 public:
  Reader(const toml::table& root, std::string name) : root_(root), name_(std::move(name)) {}

  [[noreturn]] void fail(const toml::node* n, const std::string& msg) const {
    std::ostringstream os;
    os << name_;
    if (n != nullptr && n->source().begin.line > 0) os << ':' << n->source().begin.line << ':' << n->source().begin.column;
    os << ": " << msg;
    throw ConfigError(os.str());
  }

  const toml::table* table(const std::string& t, const std::set<std::string>& allowed) {
    const toml::node* n = root_.get(t);
    if (n == nullptr) return nullptr;
    const toml::table* tbl = n->as_table();
    if (tbl == nullptr) fail(n, "'" + t + "' must be a table");
    check_keys(*tbl, t, allowed);
    return tbl;
  }

  void check_keys(const toml::table& tbl, const std::string& prefix, const std::set<std::string>& allowed) const {
    for (const auto& [k, v] : tbl) {
      const std::string key(k.str());
      if (!allowed.count(key)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(&v, "unknown key '" + prefix + "." + key + "' (allowed: " + list + ")");
      }
    }
  }

  // The value of a number node. An integer too large for a double to hold exactly (toml++'s
  // value<double>() is then empty) is rounded, so that the range check names it.
  static double number_of(const toml::node& n) {
    if (const auto* i = n.as_integer()) return static_cast<double>(i->get());
    return n.as_floating_point()->get();
  }

  // A number in [lo, hi] (open bounds when the flags say so).
  bool number(const toml::table* tbl, const std::string& prefix, const char* key, double& out, double lo, double hi, bool lo_open = false,
              bool hi_open = false) const {
    if (tbl == nullptr) return false;
    const toml::node* n = tbl->get(key);
    if (n == nullptr) return false;
    const std::string full = prefix + "." + key;
    if (!n->is_number()) fail(n, full + " must be a number (got " + type_name(*n) + ")");
    const double v = number_of(*n);
    const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
    if (!ok)
      fail(n,
           full + " = " + fmt(v) + " is out of range: allowed " + (lo_open ? "(" : "[") + fmt(lo) + ", " + fmt(hi) + (hi_open ? ")" : "]"));
    out = v;
    return true;
  }

  bool boolean(const toml::table* tbl, const std::string& prefix, const char* key, bool& out) const {
    if (tbl == nullptr) return false;
    const toml::node* n = tbl->get(key);
    if (n == nullptr) return false;
    if (!n->is_boolean()) fail(n, prefix + "." + key + " must be true or false (got " + type_name(*n) + ")");
    out = n->value<bool>().value();
    return true;
  }

  bool string(const toml::table* tbl, const std::string& prefix, const char* key, std::string& out,
              const std::vector<std::string>& choices) const {
    if (tbl == nullptr) return false;
    const toml::node* n = tbl->get(key);
    if (n == nullptr) return false;
    const std::string full = prefix + "." + key;
    if (!n->is_string()) fail(n, full + " must be a string (got " + type_name(*n) + ")");
    out = n->value<std::string>().value();
    if (!choices.empty() && std::find(choices.begin(), choices.end(), out) == choices.end()) {
      std::string list;
      for (const auto& c : choices) list += (list.empty() ? "\"" : ", \"") + c + "\"";
      fail(n, full + " = \"" + out + "\" is not one of " + list);
    }
    return true;
  }

  // An array of strings, each one of choices (any number of them, none repeated).
  bool strings(const toml::table* tbl, const std::string& prefix, const char* key, std::vector<std::string>& out,
               const std::vector<std::string>& choices) const {
    if (tbl == nullptr) return false;
    const toml::node* node = tbl->get(key);
    if (node == nullptr) return false;
    const std::string full = prefix + "." + key;
    const toml::array* a = node->as_array();
    if (a == nullptr) fail(node, full + " must be an array of strings");
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "\"" : ", \"") + c + "\"";
    out.clear();
    for (std::size_t i = 0; i < a->size(); ++i) {
      const toml::node& e = *a->get(i);
      if (!e.is_string()) fail(&e, full + "[" + std::to_string(i) + "] must be a string (got " + type_name(e) + ")");
      const std::string v = e.value<std::string>().value();
      if (std::find(choices.begin(), choices.end(), v) == choices.end())
        fail(&e, full + "[" + std::to_string(i) + "] = \"" + v + "\" is not one of " + list);
      if (std::find(out.begin(), out.end(), v) != out.end()) fail(&e, full + ": \"" + v + "\" is listed twice");
      out.push_back(v);
    }
    return true;
  }

  // An array of exactly n numbers, each in [lo, hi].
  bool numbers(const toml::table* tbl, const std::string& prefix, const char* key, double* out, int n, double lo, double hi) const {
    if (tbl == nullptr) return false;
    const toml::node* node = tbl->get(key);
    if (node == nullptr) return false;
    const std::string full = prefix + "." + key;
    const toml::array* a = node->as_array();
    if (a == nullptr || static_cast<int>(a->size()) != n) fail(node, full + " must be an array of " + std::to_string(n) + " numbers");
    for (int i = 0; i < n; ++i) {
      const toml::node& e = *a->get(static_cast<std::size_t>(i));
      if (!e.is_number()) fail(&e, full + "[" + std::to_string(i) + "] must be a number (got " + type_name(e) + ")");
      const double v = number_of(e);
      if (!std::isfinite(v) || v < lo || v > hi)
        fail(&e, full + "[" + std::to_string(i) + "] = " + fmt(v) + " is out of range: allowed [" + fmt(lo) + ", " + fmt(hi) + "]");
      out[i] = v;
    }
    return true;
  }

  // The source position of a dotted key, for errors found after parsing.
  const toml::node* find(const std::string& dotted) const { return root_.at_path(dotted).node(); }

  static std::string fmt(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
  }
  static std::string type_name(const toml::node& n) {
    switch (n.type()) {
      case toml::node_type::string: return "a string";
      case toml::node_type::integer: return "an integer";
      case toml::node_type::floating_point: return "a number";
      case toml::node_type::boolean: return "a boolean";
      case toml::node_type::array: return "an array";
      case toml::node_type::table: return "a table";
      default: return "a date or time";
    }
  }

 private:
  const toml::table& root_;
  std::string name_;
};

}  // namespace pbn::config
