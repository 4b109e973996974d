// Reports (text, JSON), the generated firmware header, and the command line.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "design.hpp"

namespace nldo_design {
namespace {

using json = nlohmann::json;

json to_json(const MatrixXd& m) {
  json a = json::array();
  for (int r = 0; r < m.rows(); ++r) {
    json row = json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    a.push_back(row);
  }
  return a;
}
json to_json(const VectorXd& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}
json to_json(const SampledMax& s) {
  return json{{"sampled", s.sampled}, {"margin", s.margin}, {"bound", s.bound},
              {"lipschitz", s.lipschitz}, {"at_q", to_json(s.arg)}};
}

std::string g17(double v) {
  std::ostringstream os;
  os << std::setprecision(17) << v;
  std::string s = os.str();
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string matrix_init(const MatrixXd& m) {
  std::ostringstream os;
  os << "{";
  for (int r = 0; r < m.rows(); ++r) {
    os << (r ? ", {" : "{");
    for (int c = 0; c < m.cols(); ++c) os << (c ? ", " : "") << g17(m(r, c));
    os << "}";
  }
  os << "}";
  return os.str();
}
std::string vector_init(const VectorXd& v) {
  std::ostringstream os;
  os << "{";
  for (int i = 0; i < v.size(); ++i) os << (i ? ", " : "") << g17(v(i));
  os << "}";
  return os.str();
}

}  // namespace

std::string report_text(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f) {
  std::ostringstream o;
  o << std::setprecision(6);
  o << "nldo_design: " << r.name << " (" << kind_name(r.kind) << ", " << r.n << " DOF), method "
    << method_name(d.method) << "\n\n";
  o << "Bounds over the workspace box and velocity box (" << b.models << " model(s)):\n";
  o << "  M^ depends on joints:";
  for (int a : b.active) o << " " << a + 1;
  o << "; grid " << b.grid_size << " points (";
  for (size_t a = 0; a < b.active.size(); ++a)
    o << (a ? " x " : "") << b.points_per_axis[a] << " @ h = " << b.spacing[a];
  o << ")\n";
  auto line = [&o](const char* name, const SampledMax& m) {
    o << "  " << std::left << std::setw(28) << name << " sampled " << std::setw(12) << m.sampled << " margin "
      << std::setw(12) << m.margin << " bound " << m.bound << "\n";
  };
  line("sigma1 = min lambda(M^)", b.sigma1);
  line("sigma2 = max lambda(M^)", b.sigma2);
  line("zeta >= max ||dM^/dt||", b.zeta);
  for (size_t a = 0; a < b.dm_norm.size(); ++a)
    line(("max ||dM^/dq" + std::to_string(b.active[a] + 1) + "||").c_str(), b.dm_norm[a]);
  o << "  zeta by the triangle inequality (sum max||dM/dq_i|| qd_i): " << b.zeta_triangle << "\n";
  o << "  margins: Lipschitz constant per axis from first and second differences of the sampled\n"
       "  function, margin = sum_a L_a h_a / 2; the design uses the "
    << (s.use_margin ? "bounds (sampled +- margin)" : "sampled values") << ".\n\n";
  o << "Design: beta = " << s.beta << " /s" << (s.nu > 0 ? ", cap nu = " + std::to_string(s.nu) : std::string()) << "\n";
  o << "  (58) with these bounds: y = (zeta + 2 beta sigma2) / 2 = " << d.analytical_y << "\n";
  o << "  Y =\n" << d.y << "\n";
  o << "  ||Y|| = " << d.y_norm << ", ||X|| = " << d.x_norm << ", Y >= s I with s = " << d.s << "\n";
  o << "  Gamma = " << d.gamma_scalar << " I\n";
  if (d.lmi_solves) o << "  CSDP solves: " << d.lmi_solves << ", cutting-plane rounds " << d.cut_rounds << ", design samples " << d.lmi_samples << "\n";
  o << "  guaranteed rate (formulation) " << d.rate_designed << " /s; (29) at " << d.verified_samples
    << " verification samples: rate " << d.rate_verified << " /s; certified (zeta or sampled minus margin) "
    << d.rate_certified << " /s\n";
  o << "  Theorem 2 (kappa = " << s.kappa << ", theta = " << s.theta << "): ball radius " << d.ball_radius
    << ", rate " << d.rate_theorem2 << " /s\n";
  o << "  noise gain ||L|| <= ||Y|| / sigma1 = " << d.noise_gain << "\n\n";
  o << "Sampled-data check at dt = " << s.period_s << " s, actuation delay " << s.actuation_delay_periods
    << " period(s): need dt lambda_max(Y M^-1) < " << d.sd_dt_lambda_limit << "\n";
  o << "  sampled max |lambda(Y M^-1)| = " << d.sd_lambda_max << " (limit " << d.sd_dt_lambda_limit << "/dt = " << d.sd_limit
    << "), certified bound " << d.sd_bound << "\n";
  o << "  dt lambda = " << s.period_s * d.sd_bound << ", margin " << d.sd_dt_lambda_limit - s.period_s * d.sd_bound
    << "; worst multiplier 1 - dt lambda = " << d.sd_multiplier << ", spectral radius " << d.sd_spectral_radius
    << " -> " << (d.sd_ok ? "STABLE" : "UNSTABLE") << "\n";
  o << "  guaranteed rate of the sampled observer (forward Euler, O(dt^2) terms of W bounded): "
    << d.rate_sampled_data << " /s\n\n";
  o << "Fixed point (int32 Q<F>, margin " << s.fixed_point_margin << "x):\n";
  for (const auto& it : f.items) o << "  " << std::left << std::setw(44) << it.name << " <= " << it.bound << "\n";
  o << "  -> Q<" << f.frac_bits << ">: range +-" << f.range << ", resolution of tau_d^ 2^-" << f.frac_bits
    << " = " << f.resolution << " N.m (N for prismatic joints)\n";
  return o.str();
}

std::string report_json(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f) {
  json j;
  j["robot"] = r.name;
  j["model"] = kind_name(r.kind);
  j["dof"] = r.n;
  j["method"] = method_name(d.method);
  j["spec"] = {{"beta", s.beta}, {"nu", s.nu}, {"sample_period_s", s.period_s}, {"q_min", to_json(s.q_min)},
               {"q_max", to_json(s.q_max)}, {"velocity_max", to_json(s.qd_max)}, {"use_margin", s.use_margin},
               {"parameter_box", s.parameter_box}};
  std::vector<int> act;
  for (int a : b.active) act.push_back(a + 1);
  json dm = json::array();
  for (const auto& m : b.dm_norm) dm.push_back(to_json(m));
  j["bounds"] = {{"active_joints", act}, {"grid_points", b.grid_size}, {"points_per_axis", b.points_per_axis},
                 {"spacing", b.spacing}, {"models", b.models}, {"sigma1", to_json(b.sigma1)},
                 {"sigma2", to_json(b.sigma2)}, {"zeta", to_json(b.zeta)}, {"dM_dq_norm", dm},
                 {"zeta_triangle", b.zeta_triangle}, {"N_abs_max", to_json(b.n_abs_max)}};
  j["design"] = {{"Y", to_json(d.y)}, {"X", to_json(d.x)}, {"Gamma", to_json(d.gamma)}, {"s", d.s},
                 {"analytical_y_58", d.analytical_y}, {"Y_norm", d.y_norm}, {"X_norm", d.x_norm},
                 {"rate_designed", d.rate_designed}, {"rate_verified", d.rate_verified},
                 {"rate_certified", d.rate_certified}, {"verified_samples", d.verified_samples},
                 {"lmi_solves", d.lmi_solves}, {"cut_rounds", d.cut_rounds}, {"lmi_samples", d.lmi_samples},
                 {"theorem2", {{"kappa", s.kappa}, {"theta", s.theta}, {"ball_radius", d.ball_radius}, {"rate", d.rate_theorem2}}},
                 {"noise_gain_bound", d.noise_gain}};
  j["sampled_data"] = {{"period_s", s.period_s}, {"lambda_max_sampled", d.sd_lambda_max},
                       {"lambda_max_bound", d.sd_bound}, {"limit_2_over_dt", 2.0 / s.period_s},
                       {"actuation_delay_periods", s.actuation_delay_periods}, {"dt_lambda_limit", d.sd_dt_lambda_limit},
                       {"limit_over_dt", d.sd_limit},
                       {"dt_lambda", s.period_s * d.sd_bound}, {"margin", d.sd_dt_lambda_limit - s.period_s * d.sd_bound},
                       {"worst_multiplier", d.sd_multiplier}, {"spectral_radius", d.sd_spectral_radius},
                       {"stable", d.sd_ok}, {"rate_sampled_data", d.rate_sampled_data}};
  json items = json::array();
  for (const auto& it : f.items) items.push_back({{"quantity", it.name}, {"bound", it.bound}});
  j["fixed_point"] = {{"items", items}, {"max_bound", f.max_bound}, {"margin", s.fixed_point_margin},
                      {"frac_bits", f.frac_bits}, {"range", f.range}, {"resolution", f.resolution}};
  return j.dump(2) + "\n";
}

std::string generate_header(const Robot& r, const Spec& s, const Bounds& b, const Design& d,
                            const FixedPoint& f, const std::string& ns) {
  const int n = r.n;
  std::ostringstream o;
  o << "// Generated by nldo_design (" << r.name << ", method " << method_name(d.method) << "). Do not edit.\n"
    << "// Bounds: sigma1 = " << b.sigma1.bound << ", sigma2 = " << b.sigma2.bound << ", zeta = " << b.zeta.bound
    << "; guaranteed rate " << d.rate_certified << " /s at dt = " << s.period_s << " s.\n"
    << "#pragma once\n\n#include <cstdint>\n\n";
  if (r.kind == RobotKind::kChain) o << "#include \"nldo/model/serial_chain.hpp\"\n\n";
  if (r.kind == RobotKind::kScara) o << "#include \"nldo/model/scara.hpp\"\n\n";
  if (r.kind == RobotKind::kPhantom) o << "#include \"nldo/model/phantom.hpp\"\n\n";
  o << "namespace " << ns << " {\n\n";
  o << "inline constexpr int kDof = " << n << ";\n";
  o << "inline constexpr double kPeriodS = " << g17(s.period_s) << ";\n";
  o << "inline constexpr double kBeta = " << g17(s.beta) << ";\n";
  o << "inline constexpr double kSigma1 = " << g17(s.use_margin ? b.sigma1.bound : b.sigma1.sampled) << ";\n";
  o << "inline constexpr double kSigma2 = " << g17(s.use_margin ? b.sigma2.bound : b.sigma2.sampled) << ";\n";
  o << "inline constexpr double kZeta = " << g17(s.use_margin ? b.zeta.bound : b.zeta.sampled) << ";\n";
  o << "inline constexpr double kRate = " << g17(d.rate_certified) << ";        // guaranteed, 1/s\n";
  o << "inline constexpr double kGamma = " << g17(d.gamma_scalar) << ";       // Gamma = kGamma I\n";
  o << "inline constexpr double kNoiseGain = " << g17(d.noise_gain) << ";   // ||L|| <= ||Y|| / sigma1\n";
  o << "inline constexpr double kY[" << n << "][" << n << "] = " << matrix_init(d.y) << ";\n";
  o << "inline constexpr double kDtY[" << n << "][" << n << "] = " << matrix_init(s.period_s * d.y) << ";\n";
  o << "inline constexpr double kX[" << n << "][" << n << "] = " << matrix_init(d.x) << ";\n";
  o << "inline constexpr double kQMin[" << n << "] = " << vector_init(s.q_min) << ";\n";
  o << "inline constexpr double kQMax[" << n << "] = " << vector_init(s.q_max) << ";\n";
  o << "inline constexpr double kQdMax[" << n << "] = " << vector_init(s.qd_max) << ";\n";
  o << "inline constexpr double kTauMax[" << n << "] = " << vector_init(r.tau_max) << ";\n";
  o << "inline constexpr int kFracBits = " << f.frac_bits << ";  // use nldo::fixed::Q<kFracBits>\n";
  o << "inline constexpr double kTauHatResolution = " << g17(f.resolution) << ";\n\n";
  if (r.kind == RobotKind::kScara) {
    const std::vector<double>& v = r.scara;
    o << "inline constexpr nldo::model::ScaraPhysical kPhysical{" << g17(v[0]) << ", " << g17(v[1]) << ", "
      << g17(v[2]) << ", " << g17(v[3]) << ", " << g17(v[4]) << ", " << g17(v[5]) << ", " << g17(v[6]) << ", "
      << g17(v[7]) << ", " << g17(v[8]) << ", " << g17(v[9]) << ", " << g17(v[10]) << ", " << g17(v[11]) << ", "
      << g17(v[12]) << "};\n";
  } else if (r.kind == RobotKind::kPhantom) {
    o << "inline constexpr nldo::model::PhantomParams kParams{{";
    for (int i = 0; i < 8; ++i) o << (i ? ", " : "") << g17(r.alpha[static_cast<size_t>(i)]);
    o << "}, " << g17(r.l1) << ", " << g17(r.l2) << "};\n";
  } else {
    o << "constexpr nldo::model::ChainDescription<" << n << "> chain_description() {\n"
      << "  nldo::model::ChainDescription<" << n << "> d{};\n"
      << "  d.gravity = nldo::model::Vector3d{" << g17(r.gravity[0]) << ", " << g17(r.gravity[1]) << ", "
      << g17(r.gravity[2]) << "};\n";
    for (int i = 0; i < n; ++i) {
      const ChainLinkJson& l = r.links[static_cast<size_t>(i)];
      o << "  d.links[" << i << "] = nldo::model::LinkDescription{" << g17(l.alpha) << ", " << g17(l.a) << ", "
        << g17(l.theta) << ", " << g17(l.d) << ", "
        << (l.prismatic ? "nldo::JointType::kPrismatic" : "nldo::JointType::kRevolute") << ", " << g17(l.axis_sign)
        << ", " << g17(l.mass) << ", {" << g17(l.com[0]) << ", " << g17(l.com[1]) << ", " << g17(l.com[2])
        << "}, {" << g17(l.inertia[0]) << ", " << g17(l.inertia[1]) << ", " << g17(l.inertia[2]) << ", "
        << g17(l.inertia[3]) << ", " << g17(l.inertia[4]) << ", " << g17(l.inertia[5]) << "}, "
        << g17(r.q_min(i)) << ", " << g17(r.q_max(i)) << ", " << g17(r.qd_max(i)) << ", " << g17(l.armature)
        << "};\n";
    }
    o << "  return d;\n}\n";
  }
  o << "\n}  // namespace " << ns << "\n";
  return o.str();
}

int run(int argc, const char* const* argv, std::string& out, std::string& err) {
  const std::string usage =
      "usage: nldo_design (--robot ROBOT.json | --urdf ARM.urdf --base LINK --tip LINK) --spec SPEC.json\n"
      "                   [--method M] [--beta B] [--nu V] [--y Y]\n"
      "                   [--period S] [--actuation-delay 0|1] [--json FILE] [--header FILE] [--namespace NS] [--quiet]\n"
      "                   [--verify [--verify-duration S] [--verify-substeps K]]\n"
      "  --verify: closed-loop simulation of the design (plant RK4 at K substeps per sample, default 10)\n"
      "            printing the measured convergence rate next to the designed one; exit 4 if the\n"
      "            Lyapunov envelope is violated or the run leaves the design's boxes.\n"
      "  --actuation-delay 1: one whole period from sample to torque (CiA 402 CST, SYNC after the\n"
      "            RPDOs): the sampled-data check needs dt lambda_max(Y M^-1) < 1 instead of 2.\n";
  std::string robot_path, spec_path, json_path, header_path, ns, method, urdf_path, base_link, tip_link;
  double beta = -1, nu = -1, y = -1, period = -1, delay = -1;
  bool quiet = false, verify = false;
  VerifyOptions vopt;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto next = [&]() -> std::string {
        if (i + 1 >= argc) throw DesignError("option " + a + " needs a value\n" + usage);
        return argv[++i];
      };
      auto number = [&](const std::string& v) {
        try {
          size_t pos = 0;
          const double d = std::stod(v, &pos);
          if (pos != v.size()) throw std::invalid_argument(v);
          return d;
        } catch (const std::exception&) {
          throw DesignError("option " + a + ": not a number: " + v);
        }
      };
      if (a == "--robot") robot_path = next();
      else if (a == "--urdf") urdf_path = next();
      else if (a == "--base") base_link = next();
      else if (a == "--tip") tip_link = next();
      else if (a == "--spec") spec_path = next();
      else if (a == "--json") json_path = next();
      else if (a == "--header") header_path = next();
      else if (a == "--namespace") ns = next();
      else if (a == "--method") method = next();
      else if (a == "--beta") beta = number(next());
      else if (a == "--nu") nu = number(next());
      else if (a == "--y") y = number(next());
      else if (a == "--period") period = number(next());
      else if (a == "--actuation-delay") delay = number(next());
      else if (a == "--quiet") quiet = true;
      else if (a == "--verify") verify = true;
      else if (a == "--verify-duration") vopt.duration_s = number(next());
      else if (a == "--verify-substeps") vopt.substeps = static_cast<int>(number(next()));
      else if (a == "--help" || a == "-h") { out = usage; return 0; }
      else throw DesignError("unknown option " + a + "\n" + usage);
    }
    if (!urdf_path.empty() && !robot_path.empty()) throw DesignError("give --robot or --urdf, not both\n" + usage);
    if (!urdf_path.empty() && (base_link.empty() || tip_link.empty()))
      throw DesignError("--urdf needs --base LINK and --tip LINK\n" + usage);
    if ((robot_path.empty() && urdf_path.empty()) || spec_path.empty())
      throw DesignError("--robot (or --urdf) and --spec are required\n" + usage);
    Robot robot;
    if (!urdf_path.empty()) {  // the same path as a robot file {"model": "urdf", ...}
      const size_t slash = urdf_path.rfind('/');
      std::string stem = urdf_path.substr(slash == std::string::npos ? 0 : slash + 1);
      stem = stem.substr(0, stem.rfind('.'));
      const json rj = {{"name", stem.empty() ? std::string("urdf") : stem}, {"model", "urdf"},
                       {"urdf", urdf_path}, {"base", base_link}, {"tip", tip_link}};
      robot = parse_robot(rj.dump(), urdf_path);
    } else {
      robot = load_robot(robot_path);
    }
    std::ifstream sf(spec_path);
    if (!sf) throw DesignError(spec_path + ": cannot open");
    std::stringstream ss;
    ss << sf.rdbuf();
    json sj;
    try {
      sj = json::parse(ss.str());
    } catch (const json::parse_error& e) {
      throw DesignError(spec_path + ": not valid JSON: " + e.what());
    }
    if (!method.empty()) sj["method"] = method;
    if (beta > 0) sj["beta"] = beta;
    if (nu > 0) sj["nu"] = nu;
    if (y > 0) { sj["y"] = y; if (method.empty()) sj["method"] = "given"; }
    if (period > 0) sj["sample_period_s"] = period;
    if (delay >= 0) sj["actuation_delay_periods"] = delay;
    const Spec spec = parse_spec(sj.dump(), spec_path, robot);
    if (verify && spec.actuation_delay_periods != 0)
      throw DesignError("--verify simulates the zero-order-hold loop only (its envelope argument has no delay); the "
                        "delayed CAN loop is checked by the CanClosedLoop tests");
    const auto models = make_models(robot, spec.parameter_box);
    const Bounds b = compute_bounds(models, spec.q_min, spec.q_max, spec.qd_max, spec.grid_points);
    Design d = design_observer(models, robot, spec, b);
    sampled_data_check(models, spec, b, d);
    const FixedPoint f = fixed_point_analysis(robot, spec, b, d);
    if (!quiet) out = report_text(robot, spec, b, d, f);
    if (!json_path.empty()) {
      std::ofstream jf(json_path);
      if (!jf) throw DesignError(json_path + ": cannot write");
      jf << report_json(robot, spec, b, d, f);
    }
    if (!d.sd_ok) {
      std::ostringstream os;
      os << std::setprecision(6) << "design REFUSED: unstable at the configured rate: dt * lambda_max(Y M^-1) = "
         << spec.period_s * std::max(d.sd_bound, d.sd_lambda_max) << " >= " << d.sd_dt_lambda_limit << " (need Y below "
         << d.sd_dt_lambda_limit << " sigma1 / dt = " << d.sd_dt_lambda_limit * (spec.use_margin ? b.sigma1.bound : b.sigma1.sampled) / spec.period_s
         << " for Y = y I, or a shorter sample period"
         << (spec.actuation_delay_periods == 1 ? "; or remove the period of actuation delay: CAN cycle sync_before_read" : "")
         << ")\n";
      err += os.str();
      return 3;
    }
    if (verify) {
      const VerifyResult v = verify_in_simulation(models, robot, spec, b, d, vopt);
      if (!quiet) out += "\n" + verify_text(spec, d, v);
      if (!(v.envelope_excess <= 0.0) || !v.in_workspace || v.max_velocity_ratio > 1.0 || v.faults != 0) {
        err += "nldo_design: verification FAILED (envelope, boxes or controller faults; see the report)\n";
        return 4;
      }
    }
    if (!header_path.empty()) {
      std::ofstream hf(header_path);
      if (!hf) throw DesignError(header_path + ": cannot write");
      hf << generate_header(robot, spec, b, d, f, ns.empty() ? "nldo_design_" + robot.name : ns);
    }
    return 0;
  } catch (const DesignError& e) {
    err += std::string("nldo_design: error: ") + e.what() + "\n";
    return 2;
  } catch (const std::exception& e) {
    err += std::string("nldo_design: error: ") + e.what() + "\n";
    return 2;
  }
}

}  // namespace nldo_design
