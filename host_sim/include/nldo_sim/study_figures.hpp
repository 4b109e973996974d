// The figure writer of every study: a gnuplot script written into the study's output folder
// and run there (`cd DIR && gnuplot <script>`), one PNG per figure and scalar, one subplot per
// joint, from the study's CSV files (columns: t, q, q_ref, tau_d, tau_hat, u, each per joint;
// study_output.hpp). The four figures:
//   positions           q_ref and q of each case
//   position errors     q_ref - q of each case
//   disturbances        tau_d and tau_d^ of each observer case (each run has its own tau_d)
//   disturbance errors  tau_d - tau_d^ of each observer case
// A study describes its joints, its cases and the names of its figures (FigureSpec); the
// figures of one scalar come from the CSV files <case><suffix>.csv (FigureSet).
#pragma once

#include <string>
#include <vector>

#include "nldo_sim/study_result.hpp"

namespace nldo::sim::plot {

struct JointAxis {
  int number;                // as the paper numbers it (the PHANToM study has joints 1 and 3)
  const char* position_unit; // "rad" or "m"
  const char* torque_unit;   // "N.m" or "N"
};

struct CaseCurves {
  std::string file_stem;    // CSV <file_stem><suffix>.csv
  std::string legend;       // e.g. "proposed NLDO"
  std::string run_name;     // e.g. "NLDO": "tau_d (NLDO run)"
  bool observer = true;     // false: no tau_d^, not in the disturbance figures
  std::string style;        // gnuplot line style of the case
  std::string true_style;   // of its true tau_d (observer cases)
};

struct FigureSpec {
  std::string program;      // for the messages, e.g. "nldo_scara_study"
  std::string script;       // e.g. "scara_figures.gp"
  std::string what;         // the script's first line, e.g. "figures 4-7 of section 5"
  std::vector<JointAxis> joints;
  std::vector<CaseCurves> cases;
  std::string file[4];      // PNG stems of the four figures, e.g. "fig4_positions"
  std::string title[4];     // e.g. "Figure 4: joint positions"
};

struct FigureSet {
  std::string suffix;        // CSV and PNG suffix of the scalar ("" for double)
  std::string scalar_label;  // for the titles
  std::vector<bool> has;     // per spec case: that run exists
};

// Names the four figures (PNG stems and titles) in the order listed at the top.
void name_figures(FigureSpec& spec, const char* const (&stems)[4], const char* const (&titles)[4]);

// The figure set of one scalar: CSV and PNG suffix "" for double, else separator + name; in the
// titles `fixed_label` (e.g. "Q16.16") for fixed point, else the name; has[] sized to the
// spec's cases with none marked yet.
FigureSet figure_set(const FigureSpec& spec, study::ScalarKind s, const std::string& name,
                     const std::string& fixed_label, const char* separator = "_");

std::string gnuplot_script(const FigureSpec& spec, const std::vector<FigureSet>& sets);

// The PNG files gnuplot_script(spec, sets) writes, in order.
std::vector<std::string> figure_files(const FigureSpec& spec, const std::vector<FigureSet>& sets);

// Writes DIR/<spec.script> and runs gnuplot on it. Returns the PNGs written (empty if gnuplot
// is missing or failed, with a message on stderr; the study's exit status is not changed).
std::vector<std::string> make_plots(const std::string& dir, const FigureSpec& spec, const std::vector<FigureSet>& sets);

}  // namespace nldo::sim::plot
