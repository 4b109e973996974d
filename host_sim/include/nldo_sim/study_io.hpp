// Small pieces shared by the study programs: the log digest, number parsing for the command
// lines, and the hand-written JSON output (no third-party JSON library).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

namespace nldo::sim {

// 64-bit FNV-1a over the bytes of doubles (little-endian order of the IEEE bit pattern, so the
// digest does not depend on the host's endianness).
class Fnv1a64 {
 public:
  void add(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    for (int i = 0; i < 8; ++i) {
      hash_ ^= (bits >> (8 * i)) & 0xffu;
      hash_ *= 0x100000001b3ull;
    }
  }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ull;
};

namespace cli {

// A whole string that is a finite number (no trailing characters).
inline bool parse_double(const std::string& s, double& out) {
  if (s.empty()) return false;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == nullptr || *end != '\0' || !std::isfinite(v)) return false;
  out = v;
  return true;
}

// One command-line argument split into `--name` and, for `--name=value`, its value.
struct Option {
  std::string name, value;
  bool has_value = false;
};

inline Option split_option(const char* argument) {
  Option o;
  o.name = argument;
  const std::size_t eq = o.name.find('=');
  if (o.name.rfind("--", 0) == 0 && eq != std::string::npos) {
    o.value = o.name.substr(eq + 1);
    o.name = o.name.substr(0, eq);
    o.has_value = true;
  }
  return o;
}

// For `--name value`: takes argv[i + 1] as the value. False if there is none.
inline bool take_value(Option& o, int& i, int argc, const char* const* argv) {
  if (o.has_value) return true;
  if (i + 1 >= argc) return false;
  o.value = argv[++i];
  o.has_value = true;
  return true;
}

}  // namespace cli

namespace json {

// A number, or null for NaN/Inf (which JSON cannot represent).
inline void number(std::FILE* f, double v) {
  if (std::isfinite(v)) std::fprintf(f, "%.17g", v);
  else std::fprintf(f, "null");
}

inline void vector(std::FILE* f, const double* v, int n) {
  std::fprintf(f, "[");
  for (int i = 0; i < n; ++i) {
    if (i) std::fprintf(f, ", ");
    number(f, v[i]);
  }
  std::fprintf(f, "]");
}

inline std::string escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      o += '\\';
      o += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      o += buf;
    } else {
      o += c;
    }
  }
  return o;
}

}  // namespace json
}  // namespace nldo::sim
