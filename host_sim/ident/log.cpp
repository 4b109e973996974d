#include "nldo_sim/ident/log.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace nldo::sim::ident {

namespace {
std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::stringstream ss(line);
  while (std::getline(ss, cell, ',')) {
    const auto b = cell.find_first_not_of(" \t\r");
    const auto e = cell.find_last_not_of(" \t\r");
    out.push_back(b == std::string::npos ? std::string() : cell.substr(b, e - b + 1));
  }
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}
}  // namespace

Result<Log> parse_log(const std::string& text, const std::string& origin) {
  Log log;
  std::stringstream ss(text);
  std::string line;
  long line_no = 0;
  int col[5] = {-1, -1, -1, -1, -1};
  const char* names[5] = {"t_s", "q1_rad", "q3_rad", "tau1_nm", "tau3_nm"};
  const char* short_names[5] = {"t", "q1", "q3", "tau1", "tau3"};
  bool header = false;
  std::size_t width = 0;
  auto fail = [&](const std::string& msg) {
    return ToolError{origin + ":" + std::to_string(line_no) + ": " + msg};
  };
  while (std::getline(ss, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> cells = split_csv(line);
    if (!header) {
      for (std::size_t c = 0; c < cells.size(); ++c)
        for (int k = 0; k < 5; ++k)
          if (cells[c] == names[k] || cells[c] == short_names[k]) {
            if (col[k] >= 0) return fail("column '" + cells[c] + "' appears twice");
            col[k] = static_cast<int>(c);
          }
      for (int k = 0; k < 5; ++k)
        if (col[k] < 0) return fail(std::string("missing column '") + names[k] + "' (header must name t_s, q1_rad, q3_rad, tau1_nm, tau3_nm)");
      header = true;
      width = cells.size();
      continue;
    }
    if (cells.size() != width)
      return fail("expected " + std::to_string(width) + " fields, got " + std::to_string(cells.size()));
    double v[5];
    for (int k = 0; k < 5; ++k) {
      const std::string& s = cells[static_cast<std::size_t>(col[k])];
      char* end = nullptr;
      v[k] = s.empty() ? 0.0 : std::strtod(s.c_str(), &end);
      if (s.empty() || end == nullptr || *end != '\0') return fail(std::string("column ") + names[k] + ": not a number: '" + s + "'");
      if (!std::isfinite(v[k])) return fail(std::string("column ") + names[k] + ": non-finite value '" + s + "'");
    }
    log.rows.push_back(LogRow{v[0], v[1], v[2], v[3], v[4]});
  }
  if (!header) return fail("empty file (no header line)");
  return log;
}

Result<Log> read_log(const std::string& path) {
  std::ifstream f(path);
  if (!f) return ToolError{path + ": cannot open"};
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_log(ss.str(), path);
}

Status write_log(const std::string& path, const Log& log) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return ToolError{path + ": cannot open for writing"};
  std::fprintf(f, "t_s,q1_rad,q3_rad,tau1_nm,tau3_nm\n");
  for (const LogRow& r : log.rows)
    std::fprintf(f, "%.17g,%.17g,%.17g,%.17g,%.17g\n", r.t_s, r.q1_rad, r.q3_rad, r.tau1_nm, r.tau3_nm);
  if (std::fclose(f) != 0) return ToolError{path + ": write failed"};
  return {};
}

}  // namespace nldo::sim::ident
