#include "pbn/json_writer.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "pbn/number_format.hpp"

namespace pbn {

std::string json_escape(std::string_view s) {
  std::string o;
  o.reserve(s.size() + 2);
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': o += "\\\""; break;
      case '\\': o += "\\\\"; break;
      case '\n': o += "\\n"; break;
      case '\r': o += "\\r"; break;
      case '\t': o += "\\t"; break;
      case '\b': o += "\\b"; break;
      case '\f': o += "\\f"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char u[8];
          std::snprintf(u, sizeof u, "\\u%04x", c);
          o += u;
        } else {
          o += ch;
        }
    }
  }
  return o;
}

void JsonWriter::value_prefix(const char* key) {
  if (first_.empty()) {
    if (!out_.empty()) throw std::logic_error("JsonWriter: one top-level value only");
    if (key != nullptr) throw std::logic_error("JsonWriter: a top-level value has no key");
    return;
  }
  if (!first_.back()) out_ += ',';
  first_.back() = false;
  out_ += '\n';
  out_.append(2 * first_.size(), ' ');
  if (key != nullptr) {
    out_ += '"';
    out_ += json_escape(key);
    out_ += "\": ";
  }
}

JsonWriter& JsonWriter::begin_object(const char* key) {
  value_prefix(key);
  out_ += '{';
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::begin_array(const char* key) {
  value_prefix(key);
  out_ += '[';
  first_.push_back(true);
  return *this;
}

void JsonWriter::close(char bracket) {
  if (first_.empty()) throw std::logic_error("JsonWriter: nothing to close");
  const bool empty = first_.back();
  first_.pop_back();
  if (!empty) {
    out_ += '\n';
    out_.append(2 * first_.size(), ' ');
  }
  out_ += bracket;
}

JsonWriter& JsonWriter::end_object() {
  close('}');
  return *this;
}
JsonWriter& JsonWriter::end_array() {
  close(']');
  return *this;
}

JsonWriter& JsonWriter::number(const char* key, double v, int digits) {
  value_prefix(key);
  if (std::isfinite(v))
    append_general(out_, v, digits);
  else
    out_ += "null";
  return *this;
}
JsonWriter& JsonWriter::fixed(const char* key, double v, int decimals) {
  value_prefix(key);
  if (std::isfinite(v)) {
    char b[400];  // %.*f of 1e308 with a few decimals fits
    std::snprintf(b, sizeof b, "%.*f", decimals, v);
    out_ += b;
  } else {
    out_ += "null";
  }
  return *this;
}

JsonWriter& JsonWriter::integer(const char* key, long long v) {
  value_prefix(key);
  out_ += std::to_string(v);
  return *this;
}

JsonWriter& JsonWriter::boolean(const char* key, bool v) {
  value_prefix(key);
  out_ += v ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::string(const char* key, std::string_view v) {
  value_prefix(key);
  out_ += '"';
  out_ += json_escape(v);
  out_ += '"';
  return *this;
}

JsonWriter& JsonWriter::null(const char* key) {
  value_prefix(key);
  out_ += "null";
  return *this;
}

std::string JsonWriter::str() const {
  if (!first_.empty()) throw std::logic_error("JsonWriter: an object or array is still open");
  return out_ + "\n";
}

}  // namespace pbn
