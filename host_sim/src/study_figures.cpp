#include "nldo_sim/study_figures.hpp"

#include <cstdio>
#include <cstdlib>

namespace nldo::sim::plot {
namespace {

std::string col(int c) { return "column(" + std::to_string(c) + ")"; }

// Column numbers (1-based) in the CSV of n joints.
int c_q(int j) { return 2 + j; }
int c_qref(int n, int j) { return 2 + n + j; }
int c_taud(int n, int j) { return 2 + 2 * n + j; }
int c_tauhat(int n, int j) { return 2 + 3 * n + j; }

struct Line {
  std::string file, expr, title, style;
};

std::string plot_cmd(const std::vector<Line>& lines) {
  std::string s = "plot ";
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const Line& l = lines[i];
    s += (i ? ", \\\n     " : "") + std::string("'") + l.file + "' skip 1 using 1:(" + l.expr + ") with lines " +
         l.style + " title '" + l.title + "'";
  }
  return s + "\n";
}

std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (const char c : s) {
    if (c == '\'') o += "'\\''";
    else o += c;
  }
  return o + "'";
}

bool any_case(const FigureSet& f) {
  for (const bool h : f.has)
    if (h) return true;
  return false;
}

bool any_observer(const FigureSpec& spec, const FigureSet& f) {
  for (std::size_t c = 0; c < spec.cases.size(); ++c)
    if (f.has[c] && spec.cases[c].observer) return true;
  return false;
}

}  // namespace

std::string gnuplot_script(const FigureSpec& spec, const std::vector<FigureSet>& sets) {
  const int n = static_cast<int>(spec.joints.size());
  const std::string layout = std::to_string((n + 1) / 2) + "," + std::to_string(n > 1 ? 2 : 1);
  std::string s;
  s += "# Written by " + spec.program + ": " + spec.what + ". Run in this folder: gnuplot " + spec.script + "\n";
  s += "set terminal pngcairo size 1600,1100 font 'Sans,11' noenhanced\n";
  s += "set datafile separator ','\n";
  s += "set grid\nset key below horizontal font ',9'\nset xlabel 't (s)'\n";
  // Line style 1: the reference; then one per case; then the true tau_d of each observer case.
  s += "set style line 1 lc rgb '#000000' dt 2 lw 1.5\n";
  std::vector<int> ls(spec.cases.size()), ls_true(spec.cases.size(), 0);
  int next = 2;
  for (std::size_t c = 0; c < spec.cases.size(); ++c) {
    ls[c] = next++;
    s += "set style line " + std::to_string(ls[c]) + " " + spec.cases[c].style + "\n";
  }
  for (std::size_t c = 0; c < spec.cases.size(); ++c) {
    if (!spec.cases[c].observer) continue;
    ls_true[c] = next++;
    s += "set style line " + std::to_string(ls_true[c]) + " " + spec.cases[c].true_style + "\n";
  }
  auto style = [](int l) { return "ls " + std::to_string(l); };
  for (const FigureSet& f : sets) {
    if (!any_case(f)) continue;
    std::vector<std::string> csv;
    std::string any;
    for (std::size_t c = 0; c < spec.cases.size(); ++c) {
      csv.push_back(spec.cases[c].file_stem + f.suffix + ".csv");
      if (f.has[c]) any = csv.back();
    }
    const std::string tag = " (controller in " + f.scalar_label + ", plant in double)";
    auto figure = [&](int which, auto&& lines_of_joint) {
      s += "\nset output '" + spec.file[which] + f.suffix + ".png'\n";
      s += "set multiplot layout " + layout + " title '" + spec.title[which] + tag + "'\n";
      for (int j = 0; j < n; ++j) s += lines_of_joint(j);
      s += "unset multiplot\n";
    };
    auto joint_head = [&](int j, const std::string& ylabel, const char* unit) {
      const std::string num = std::to_string(spec.joints[static_cast<std::size_t>(j)].number);
      return "set title 'joint " + num + "'\nset ylabel '" + ylabel + num + " (" + unit + ")'\n";
    };
    figure(0, [&](int j) {
      std::vector<Line> l;
      l.push_back({any, col(c_qref(n, j)), "reference", style(1)});
      for (std::size_t c = 0; c < spec.cases.size(); ++c)
        if (f.has[c]) l.push_back({csv[c], col(c_q(j)), spec.cases[c].legend, style(ls[c])});
      return joint_head(j, "q", spec.joints[static_cast<std::size_t>(j)].position_unit) + plot_cmd(l);
    });
    figure(1, [&](int j) {
      std::vector<Line> l;
      const std::string e = col(c_qref(n, j)) + "-" + col(c_q(j));
      for (std::size_t c = 0; c < spec.cases.size(); ++c)
        if (f.has[c]) l.push_back({csv[c], e, spec.cases[c].legend, style(ls[c])});
      return joint_head(j, "e", spec.joints[static_cast<std::size_t>(j)].position_unit) + plot_cmd(l);
    });
    if (!any_observer(spec, f)) continue;
    figure(2, [&](int j) {
      std::vector<Line> l;
      for (std::size_t c = 0; c < spec.cases.size(); ++c) {
        if (!f.has[c] || !spec.cases[c].observer) continue;
        l.push_back({csv[c], col(c_taud(n, j)), "tau_d (" + spec.cases[c].run_name + " run)", style(ls_true[c])});
        l.push_back({csv[c], col(c_tauhat(n, j)), "tau_d^ " + spec.cases[c].legend, style(ls[c])});
      }
      return joint_head(j, "tau_d", spec.joints[static_cast<std::size_t>(j)].torque_unit) + plot_cmd(l);
    });
    figure(3, [&](int j) {
      std::vector<Line> l;
      const std::string e = col(c_taud(n, j)) + "-" + col(c_tauhat(n, j));
      for (std::size_t c = 0; c < spec.cases.size(); ++c)
        if (f.has[c] && spec.cases[c].observer) l.push_back({csv[c], e, spec.cases[c].legend, style(ls[c])});
      return joint_head(j, "error ", spec.joints[static_cast<std::size_t>(j)].torque_unit) + plot_cmd(l);
    });
  }
  s += "set output\n";
  return s;
}

std::vector<std::string> figure_files(const FigureSpec& spec, const std::vector<FigureSet>& sets) {
  std::vector<std::string> r;
  for (const FigureSet& f : sets) {
    if (!any_case(f)) continue;
    r.push_back(spec.file[0] + f.suffix + ".png");
    r.push_back(spec.file[1] + f.suffix + ".png");
    if (any_observer(spec, f)) {
      r.push_back(spec.file[2] + f.suffix + ".png");
      r.push_back(spec.file[3] + f.suffix + ".png");
    }
  }
  return r;
}

std::vector<std::string> make_plots(const std::string& dir, const FigureSpec& spec, const std::vector<FigureSet>& sets) {
  const char* program = spec.program.c_str();
  const std::string script = dir + "/" + spec.script;
  std::FILE* f = std::fopen(script.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "%s: cannot write %s; no plots\n", program, script.c_str());
    return {};
  }
  const std::string text = gnuplot_script(spec, sets);
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !written) {
    std::fprintf(stderr, "%s: cannot write %s; no plots\n", program, script.c_str());
    return {};
  }
  if (std::system("command -v gnuplot >/dev/null 2>&1") != 0) {
    std::fprintf(stderr,
                 "%s: gnuplot not found: NO PNG FIGURES were made (install the Debian package "
                 "gnuplot-nox, e.g. toolchain/install-deps.sh, then run: cd %s && gnuplot %s)\n",
                 program, shell_quote(dir).c_str(), spec.script.c_str());
    return {};
  }
  const std::string cmd = "cd " + shell_quote(dir) + " && gnuplot " + spec.script;
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "%s: gnuplot failed on %s: the PNG figures may be missing\n", program, script.c_str());
    return {};
  }
  return figure_files(spec, sets);
}

void name_figures(FigureSpec& spec, const char* const (&stems)[4], const char* const (&titles)[4]) {
  for (int k = 0; k < 4; ++k) {
    spec.file[k] = stems[k];
    spec.title[k] = titles[k];
  }
}

FigureSet figure_set(const FigureSpec& spec, study::ScalarKind s, const std::string& name,
                     const std::string& fixed_label, const char* separator) {
  FigureSet fs;
  fs.suffix = s == study::ScalarKind::kDouble ? "" : separator + name;
  fs.scalar_label = s == study::ScalarKind::kFixed ? fixed_label : name;
  fs.has.assign(spec.cases.size(), false);
  return fs;
}

}  // namespace nldo::sim::plot
