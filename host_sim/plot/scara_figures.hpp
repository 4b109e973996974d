// The gnuplot script for the equivalents of figures 4-7 of the paper (section 5), written by
// nldo_scara_study into its output folder and run there (`cd DIR && gnuplot scara_figures.gp`).
// One PNG per figure and scalar, each with 4 subplots (one per joint), from the study's CSV
// files (columns: t, q1..4, q_ref1..4, tau_d1..4, tau_hat1..4, u1..4):
//   fig4_positions<sfx>.png         q_ref and q of each case            (figure 4)
//   fig5_position_errors<sfx>.png   q_ref - q of each case              (figure 5)
//   fig6_disturbances<sfx>.png      tau_d and tau_d^, two observer cases (figure 6)
//   fig7_disturbance_errors<sfx>.png tau_d - tau_d^, two observer cases  (figure 7)
// <sfx> is empty for double and _float / _q16 for the other scalars.
#pragma once

#include <string>
#include <vector>

namespace nldo::sim::plot {

struct FigureSet {
  std::string suffix;        // "" (double), "_float", "_q16": CSV <case><suffix>.csv
  std::string scalar_label;  // for the titles
  bool has_none = false, has_liu_peng = false, has_nldo = false;
};

namespace detail {

inline std::string col(int c) { return "column(" + std::to_string(c) + ")"; }

// Column numbers (1-based) in the CSV.
inline int c_q(int j) { return 2 + j; }
inline int c_qref(int j) { return 6 + j; }
inline int c_taud(int j) { return 10 + j; }
inline int c_tauhat(int j) { return 14 + j; }

inline const char* joint_unit(int j) { return j == 2 ? "m" : "rad"; }
inline const char* torque_unit(int j) { return j == 2 ? "N" : "N.m"; }

struct Line {
  std::string file, expr, title, style;
};

inline std::string plot_cmd(const std::vector<Line>& lines) {
  std::string s = "plot ";
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const Line& l = lines[i];
    s += (i ? ", \\\n     " : "") + std::string("'") + l.file + "' skip 1 using 1:(" + l.expr + ") with lines " +
         l.style + " title '" + l.title + "'";
  }
  return s + "\n";
}

}  // namespace detail

inline std::string gnuplot_script(const std::vector<FigureSet>& sets) {
  using detail::col;
  std::string s;
  s += "# Written by nldo_scara_study: figures 4-7 of section 5. Run in this folder: gnuplot scara_figures.gp\n";
  s += "set terminal pngcairo size 1600,1100 font 'Sans,11' noenhanced\n";
  s += "set datafile separator ','\n";
  s += "set grid\nset key below horizontal font ',9'\nset xlabel 't (s)'\n";
  s += "set style line 1 lc rgb '#000000' dt 2 lw 1.5\n";   // reference / true disturbance
  s += "set style line 2 lc rgb '#d62728' lw 1.5\n";        // no DOB
  s += "set style line 3 lc rgb '#1f77b4' lw 1.5\n";        // Liu & Peng
  s += "set style line 4 lc rgb '#2ca02c' lw 1.5\n";        // proposed NLDO
  s += "set style line 5 lc rgb '#7fb3d5' dt 2 lw 1.2\n";   // true tau_d of the Liu & Peng run
  s += "set style line 6 lc rgb '#333333' dt 3 lw 1.2\n";   // true tau_d of the NLDO run
  for (const FigureSet& f : sets) {
    const std::string none = "none" + f.suffix + ".csv", lp = "liu-peng" + f.suffix + ".csv",
                      nl = "nldo" + f.suffix + ".csv";
    const std::string any = f.has_nldo ? nl : (f.has_liu_peng ? lp : none);
    const bool any_case = f.has_none || f.has_liu_peng || f.has_nldo;
    if (!any_case) continue;
    const std::string tag = " (controller in " + f.scalar_label + ", plant in double)";

    // Figure 4: positions with references.
    s += "\nset output 'fig4_positions" + f.suffix + ".png'\n";
    s += "set multiplot layout 2,2 title 'Figure 4: joint positions" + tag + "'\n";
    for (int j = 0; j < 4; ++j) {
      std::vector<detail::Line> l;
      l.push_back({any, col(detail::c_qref(j)), "reference", "ls 1"});
      if (f.has_none) l.push_back({none, col(detail::c_q(j)), "no DOB", "ls 2"});
      if (f.has_liu_peng) l.push_back({lp, col(detail::c_q(j)), "Liu & Peng DOB", "ls 3"});
      if (f.has_nldo) l.push_back({nl, col(detail::c_q(j)), "proposed NLDO", "ls 4"});
      s += "set title 'joint " + std::to_string(j + 1) + "'\nset ylabel 'q" + std::to_string(j + 1) + " (" +
           detail::joint_unit(j) + ")'\n" + detail::plot_cmd(l);
    }
    s += "unset multiplot\n";

    // Figure 5: position tracking errors.
    s += "\nset output 'fig5_position_errors" + f.suffix + ".png'\n";
    s += "set multiplot layout 2,2 title 'Figure 5: position tracking errors q_ref - q" + tag + "'\n";
    for (int j = 0; j < 4; ++j) {
      std::vector<detail::Line> l;
      const std::string e = col(detail::c_qref(j)) + "-" + col(detail::c_q(j));
      if (f.has_none) l.push_back({none, e, "no DOB", "ls 2"});
      if (f.has_liu_peng) l.push_back({lp, e, "Liu & Peng DOB", "ls 3"});
      if (f.has_nldo) l.push_back({nl, e, "proposed NLDO", "ls 4"});
      s += "set title 'joint " + std::to_string(j + 1) + "'\nset ylabel 'e" + std::to_string(j + 1) + " (" +
           detail::joint_unit(j) + ")'\n" + detail::plot_cmd(l);
    }
    s += "unset multiplot\n";

    if (!f.has_liu_peng && !f.has_nldo) continue;
    // Figure 6: disturbances and their estimates (each run has its own true tau_d).
    s += "\nset output 'fig6_disturbances" + f.suffix + ".png'\n";
    s += "set multiplot layout 2,2 title 'Figure 6: disturbance tau_d and estimate tau_d^" + tag + "'\n";
    for (int j = 0; j < 4; ++j) {
      std::vector<detail::Line> l;
      if (f.has_liu_peng) {
        l.push_back({lp, col(detail::c_taud(j)), "tau_d (Liu & Peng run)", "ls 5"});
        l.push_back({lp, col(detail::c_tauhat(j)), "tau_d^ Liu & Peng DOB", "ls 3"});
      }
      if (f.has_nldo) {
        l.push_back({nl, col(detail::c_taud(j)), "tau_d (NLDO run)", "ls 6"});
        l.push_back({nl, col(detail::c_tauhat(j)), "tau_d^ proposed NLDO", "ls 4"});
      }
      s += "set title 'joint " + std::to_string(j + 1) + "'\nset ylabel 'tau_d" + std::to_string(j + 1) + " (" +
           detail::torque_unit(j) + ")'\n" + detail::plot_cmd(l);
    }
    s += "unset multiplot\n";

    // Figure 7: disturbance tracking errors.
    s += "\nset output 'fig7_disturbance_errors" + f.suffix + ".png'\n";
    s += "set multiplot layout 2,2 title 'Figure 7: disturbance tracking errors tau_d - tau_d^" + tag + "'\n";
    for (int j = 0; j < 4; ++j) {
      std::vector<detail::Line> l;
      const std::string e = col(detail::c_taud(j)) + "-" + col(detail::c_tauhat(j));
      if (f.has_liu_peng) l.push_back({lp, e, "Liu & Peng DOB", "ls 3"});
      if (f.has_nldo) l.push_back({nl, e, "proposed NLDO", "ls 4"});
      s += "set title 'joint " + std::to_string(j + 1) + "'\nset ylabel 'error " + std::to_string(j + 1) + " (" +
           detail::torque_unit(j) + ")'\n" + detail::plot_cmd(l);
    }
    s += "unset multiplot\n";
  }
  s += "set output\n";
  return s;
}

// The PNG files gnuplot_script(sets) writes, in order.
inline std::vector<std::string> figure_files(const std::vector<FigureSet>& sets) {
  std::vector<std::string> r;
  for (const FigureSet& f : sets) {
    if (!(f.has_none || f.has_liu_peng || f.has_nldo)) continue;
    r.push_back("fig4_positions" + f.suffix + ".png");
    r.push_back("fig5_position_errors" + f.suffix + ".png");
    if (f.has_liu_peng || f.has_nldo) {
      r.push_back("fig6_disturbances" + f.suffix + ".png");
      r.push_back("fig7_disturbance_errors" + f.suffix + ".png");
    }
  }
  return r;
}

}  // namespace nldo::sim::plot
