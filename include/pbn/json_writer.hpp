#pragma once
// The one JSON writer of pbn's output files (metrics.json, summary.json, paper.json,
// controller_metrics.json, virtual_bench_metrics.json): every string escaped (RFC 8259), a
// non-finite number written as null, so that every file stays valid whatever a fault text or a
// zone name holds. Not for the real-time path (it allocates).
//
//   JsonWriter w;
//   w.begin_object().string("state", "fault").number("mean_mm", 0.0971).begin_object("datagrams")
//    .integer("lost", 3).end_object().end_object();
//   w.str()  ->  {"state": "fault", "mean_mm": 0.0971, "datagrams": {"lost": 3}} (pretty-printed)

#include <string>
#include <string_view>
#include <vector>

namespace pbn {

/// s as the body of a JSON (and TOML basic) string: quotes, backslashes and control characters escaped.
std::string json_escape(std::string_view s);

class JsonWriter {
 public:
  /// An object or array as a value: of the enclosing object (key), or of an array / the top (no key).
  JsonWriter& begin_object(const char* key = nullptr);
  JsonWriter& end_object();
  JsonWriter& begin_array(const char* key = nullptr);
  JsonWriter& end_array();
  /// %.{digits}g; non-finite: null.
  JsonWriter& number(const char* key, double v, int digits = 6);
  /// %.{decimals}f; non-finite: null.
  JsonWriter& fixed(const char* key, double v, int decimals);
  JsonWriter& integer(const char* key, long long v);
  JsonWriter& boolean(const char* key, bool v);
  JsonWriter& string(const char* key, std::string_view v);
  JsonWriter& null(const char* key);

  /// The document, with a final newline; throws std::logic_error if an object or array is open.
  std::string str() const;

 private:
  void value_prefix(const char* key);
  void close(char bracket);
  std::string out_;
  std::vector<bool> first_;  ///< per open level: no member written yet
};

}  // namespace pbn
