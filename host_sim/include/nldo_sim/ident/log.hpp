// The identification log: CSV, one header line, one row per control sample.
//     t_s,q1_rad,q3_rad,tau1_nm,tau3_nm
// t_s: sample time in s (uniform step); q1_rad, q3_rad: measured joint angles in rad (joint 2
// locked at 0); tau1_nm, tau3_nm: the joint torque in N.m APPLIED over [t_k, t_k + T) (zero-
// order hold) -- the torque commanded from sample k, after any limit. Columns may come in any
// order and extra columns are ignored; the short names t, q1, q3, tau1, tau3 are accepted.
// Lines starting with '#' are comments. Defined in host_sim/ident/log.cpp.
#pragma once

#include <string>
#include <vector>

#include "nldo_sim/result.hpp"

namespace nldo::sim::ident {

struct LogRow {
  double t_s = 0, q1_rad = 0, q3_rad = 0, tau1_nm = 0, tau3_nm = 0;
};

struct Log {
  std::vector<LogRow> rows;
};

// Parses CSV text. Errors name the line and column.
Result<Log> parse_log(const std::string& text, const std::string& origin);
Result<Log> read_log(const std::string& path);
// %.17g: the file round-trips bit-exactly.
Status write_log(const std::string& path, const Log& log);

}  // namespace nldo::sim::ident
