// Reports (text, JSON), the generated firmware header, and the command line.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "contact_thresholds.hpp"
#include "design.hpp"
#include "failure.hpp"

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
    << d.rate_sampled_data << " /s\n";
  if (d.sl_valid) {
    o << "  discrete-time Lyapunov certificate (A' P A <= rho^2 P for every M^ in the boxes, P = P2 (x) X,\n"
         "  eig(Y M^-1) in [" << d.sl_mu_min << ", " << d.sl_mu_max << "], " << d.sl_lmi_solves << " CSDP solves): rho = "
      << std::setprecision(9) << d.sl_rho << std::setprecision(6) << " (vertex spectral radius " << std::setprecision(9)
      << d.sl_spectral_lower << std::setprecision(6) << "), guaranteed sampled rate " << d.rate_sampled_lmi << " /s\n";
  } else {
    o << "  discrete-time Lyapunov certificate: not applicable (Y not symmetric positive definite)\n";
  }
  o << "  rates (1/s): continuous certified " << d.rate_certified << ", sampled (W bound) " << d.rate_sampled_data
    << ", sampled (discrete Lyapunov) " << d.rate_sampled_lmi << "\n\n";
  o << "Fixed point (int32 Q<F>, margin " << s.fixed_point_margin << "x):\n";
  if (f.step.present) o << "  norm bounds (a comparison; the step certificate below decides F):\n";
  for (const auto& it : f.items) o << "  " << std::left << std::setw(44) << it.name << " <= " << it.bound << "\n";
  if (f.step.present) o << "  the norm bounds would allow Q<" << f.observer_frac_bits << ">\n";
  if (f.chain.present) {
    const double lsb = f.resolution;
    o << "  chain range certificate (CRBA / RNEA on interval + rounding-error scalars over the workspace x\n"
         "  velocity box, " << f.chain.boxes << " sub-boxes): every value formed <= " << f.chain.max_magnitude
      << " -> Q<" << f.chain.frac_bits << "> (with margin " << s.fixed_point_margin << "x)\n";
    o << "    " << std::left << std::setw(26) << "quantity" << std::setw(14) << "bound" << std::setw(10) << "bits"
      << "LSB / bound\n";
    for (const auto& it : f.chain.items)
      o << "    " << std::left << std::setw(26) << it.name << std::setw(14) << it.bound << std::setw(10)
        << (it.bound > 0 ? std::log2(it.bound / lsb) : 0.0) << (it.bound > 0 ? lsb / it.bound : 0.0) << "\n";
    const double sigma1 = s.use_margin ? b.sigma1.bound : b.sigma1.sampled;
    o << "    rounding error at Q<" << f.frac_bits << ">: M^ <= " << f.chain.mass_matrix_err_lsb << " LSB ("
      << f.chain.mass_matrix_err_lsb * lsb << ", " << f.chain.mass_matrix_err_lsb * lsb / sigma1
      << " of sigma1), N^ <= " << f.chain.nonlinear_effects_err_lsb << " LSB ("
      << f.chain.nonlinear_effects_err_lsb * lsb << " N.m)\n";
  }
  if (f.step.present) {
    const double lsb = f.resolution;
    o << "  step certificate (the model, the CTC and the observer's update on interval + rounding-error\n"
         "  scalars; qd, tau, z, qdd_d, e, e' over their boxes; " << f.step.boxes << " sub-boxes, each halved "
      << f.step.min_bisections << " to " << f.step.bisections << " times: " << f.step.leaves
      << " analysed): every value formed <= " << f.step.max_magnitude << " -> Q<" << f.step.frac_bits
      << "> (with margin " << s.fixed_point_margin << "x)\n";
    o << "    " << std::left << std::setw(40) << "quantity" << std::setw(14) << "bound" << std::setw(10) << "bits"
      << "LSB / bound\n";
    for (const auto& it : f.step.items)
      o << "    " << std::left << std::setw(40) << it.name << std::setw(14) << it.bound << std::setw(10)
        << (it.bound > 0 ? std::log2(it.bound / lsb) : 0.0) << (it.bound > 0 ? lsb / it.bound : 0.0) << "\n";
  }
  o << "  -> Q<" << f.frac_bits << ">: range +-" << f.range << ", resolution of tau_d^ 2^-" << f.frac_bits
    << " = " << f.resolution << " N.m (N for prismatic joints)\n";
  return o.str();
}

std::string report_json(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f,
                        const VerifyResult* v) {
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
                       {"stable", d.sd_ok}, {"rate_sampled_data", d.rate_sampled_data},
                       {"lyapunov", {{"applicable", d.sl_valid}, {"mu_min", d.sl_mu_min}, {"mu_max", d.sl_mu_max},
                                     {"rho", d.sl_rho}, {"vertex_spectral_radius", d.sl_spectral_lower},
                                     {"P2", to_json(d.sl_p2)}, {"csdp_solves", d.sl_lmi_solves},
                                     {"rate", d.rate_sampled_lmi}}}};
  j["rates"] = {{"continuous_certified", d.rate_certified}, {"sampled_w_bound", d.rate_sampled_data},
                {"sampled_lyapunov", d.rate_sampled_lmi}};
  if (v != nullptr) {
    j["rates"]["measured_sqrt_w"] = v->rate_measured;
    j["rates"]["measured_sqrt_w_worst"] = v->rate_worst;
    j["rates"]["measured_error"] = v->error_rate_measured;
    j["rates"]["measured_p_norm"] = v->rate_measured_p;
    j["verification"] = {{"duration_s", v->duration_s}, {"samples", v->samples}, {"window_samples", v->window_samples},
                         {"w_envelope", v->w_envelope}, {"envelope_excess", v->envelope_excess},
                         {"p_envelope", v->p_envelope}, {"envelope_excess_p", v->envelope_excess_p},
                         {"floor", v->floor}, {"floor_p", v->floor_p}, {"error0", v->error0},
                         {"error_final", v->error_final}, {"max_velocity_ratio", v->max_velocity_ratio},
                         {"in_workspace", v->in_workspace}, {"faults", v->faults}};
  }
  json items = json::array();
  for (const auto& it : f.items) items.push_back({{"quantity", it.name}, {"bound", it.bound}});
  j["fixed_point"] = {{"items", items}, {"max_bound", f.max_bound}, {"margin", s.fixed_point_margin},
                      {"frac_bits", f.frac_bits}, {"range", f.range}, {"resolution", f.resolution},
                      {"observer_frac_bits", f.observer_frac_bits}};
  if (f.chain.present) {
    const double sigma1 = s.use_margin ? b.sigma1.bound : b.sigma1.sampled;
    json ci = json::array();
    for (const auto& it : f.chain.items)
      ci.push_back({{"quantity", it.name}, {"bound", it.bound}, {"lsb", f.resolution},
                    {"bits", it.bound > 0 ? std::log2(it.bound / f.resolution) : 0.0},
                    {"relative_lsb", it.bound > 0 ? f.resolution / it.bound : 0.0}});
    j["fixed_point"]["chain_certificate"] = {
        {"frac_bits", f.chain.frac_bits}, {"splits", f.chain.splits}, {"boxes", f.chain.boxes},
        {"max_magnitude", f.chain.max_magnitude}, {"items", ci},
        {"mass_matrix_error_lsb", f.chain.mass_matrix_err_lsb},
        {"mass_matrix_error", f.chain.mass_matrix_err_lsb * f.resolution},
        {"mass_matrix_error_over_sigma1", f.chain.mass_matrix_err_lsb * f.resolution / sigma1},
        {"nonlinear_effects_error_lsb", f.chain.nonlinear_effects_err_lsb},
        {"nonlinear_effects_error", f.chain.nonlinear_effects_err_lsb * f.resolution}};
  }
  if (f.step.present) {
    json si = json::array();
    for (const auto& it : f.step.items)
      si.push_back({{"quantity", it.name}, {"bound", it.bound}, {"lsb", f.resolution},
                    {"bits", it.bound > 0 ? std::log2(it.bound / f.resolution) : 0.0},
                    {"relative_lsb", it.bound > 0 ? f.resolution / it.bound : 0.0}});
    j["fixed_point"]["step_certificate"] = {
        {"frac_bits", f.step.frac_bits}, {"boxes", f.step.boxes}, {"leaves", f.step.leaves},
        {"min_bisections", f.step.min_bisections}, {"bisections", f.step.bisections},
        {"max_magnitude", f.step.max_magnitude}, {"items", si}};
  }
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

namespace {

struct CommandLine {
  std::string robot_path, spec_path, json_path, header_path, ns, method, urdf_path, base_link, tip_link;
  std::string contact_path;  // --contact FILE: derive the collision thresholds (contact_thresholds.hpp)
  double beta = -1, nu = -1, y = -1, period = -1, delay = -1, substeps = 0;
  bool quiet = false, verify = false, help = false;
  VerifyOptions vopt;
};

std::optional<double> parse_number(const std::string& v) {
  try {  // std::stod throws on text that is no number and on overflow
    size_t pos = 0;
    const double d = std::stod(v, &pos);
    if (pos == v.size()) return d;
  } catch (const std::logic_error&) {
  }
  return std::nullopt;
}

Result<CommandLine> parse_command_line(int argc, const char* const* argv, const std::string& usage) {
  CommandLine c;
  const std::map<std::string, std::string*> text = {
      {"--robot", &c.robot_path},   {"--urdf", &c.urdf_path},     {"--base", &c.base_link},
      {"--tip", &c.tip_link},       {"--spec", &c.spec_path},     {"--json", &c.json_path},
      {"--header", &c.header_path}, {"--namespace", &c.ns},       {"--method", &c.method},
      {"--contact", &c.contact_path}};
  const std::map<std::string, double*> number = {
      {"--beta", &c.beta},     {"--nu", &c.nu},
      {"--y", &c.y},           {"--period", &c.period},
      {"--actuation-delay", &c.delay}, {"--verify-duration", &c.vopt.duration_s},
      {"--verify-substeps", &c.substeps}};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--quiet") { c.quiet = true; continue; }
    if (a == "--verify") { c.verify = true; continue; }
    if (a == "--help" || a == "-h") { c.help = true; return c; }
    const auto t = text.find(a);
    const auto n = number.find(a);
    if (t == text.end() && n == number.end()) return ToolError{"unknown option " + a + "\n" + usage};
    if (i + 1 >= argc) return ToolError{"option " + a + " needs a value\n" + usage};
    const std::string v = argv[++i];
    if (t != text.end()) {
      *t->second = v;
      continue;
    }
    const std::optional<double> d = parse_number(v);
    if (!d) return ToolError{"option " + a + ": not a number: " + v};
    *n->second = *d;
    if (n->second == &c.substeps) c.vopt.substeps = static_cast<int>(*d);
  }
  if (!c.urdf_path.empty() && !c.robot_path.empty()) return ToolError{"give --robot or --urdf, not both\n" + usage};
  if (!c.urdf_path.empty() && (c.base_link.empty() || c.tip_link.empty()))
    return ToolError{"--urdf needs --base LINK and --tip LINK\n" + usage};
  if ((c.robot_path.empty() && c.urdf_path.empty()) || c.spec_path.empty())
    return ToolError{"--robot (or --urdf) and --spec are required\n" + usage};
  return c;
}

// --urdf: the same path as a robot file {"model": "urdf", ...}.
Result<Robot> load_command_line_robot(const CommandLine& c) {
  if (c.urdf_path.empty()) return load_robot(c.robot_path);
  const Result<std::string> text = detail::guarded(c.urdf_path, [&] {
    const size_t slash = c.urdf_path.rfind('/');
    std::string stem = c.urdf_path.substr(slash == std::string::npos ? 0 : slash + 1);
    stem = stem.substr(0, stem.rfind('.'));
    const json rj = {{"name", stem.empty() ? std::string("urdf") : stem}, {"model", "urdf"},
                     {"urdf", c.urdf_path}, {"base", c.base_link}, {"tip", c.tip_link}};
    return rj.dump();  // throws on names that are not UTF-8
  });
  if (!text) return text.error();
  return parse_robot(text.value(), c.urdf_path);
}

// The spec file with the command line's overrides.
Result<Spec> load_command_line_spec(const CommandLine& c, const Robot& robot) {
  std::ifstream sf(c.spec_path);
  if (!sf) return ToolError{c.spec_path + ": cannot open"};
  std::stringstream ss;
  ss << sf.rdbuf();
  const Result<std::string> text = detail::guarded(c.spec_path, [&] {
    json sj;
    try {
      sj = json::parse(ss.str());
    } catch (const json::parse_error& e) {
      detail::fail(c.spec_path + ": not valid JSON: " + e.what());
    }
    if (!c.method.empty()) sj["method"] = c.method;
    if (c.beta > 0) sj["beta"] = c.beta;
    if (c.nu > 0) sj["nu"] = c.nu;
    if (c.y > 0) {
      sj["y"] = c.y;
      if (c.method.empty()) sj["method"] = "given";
    }
    if (c.period > 0) sj["sample_period_s"] = c.period;
    if (c.delay >= 0) sj["actuation_delay_periods"] = c.delay;
    return sj.dump();
  });
  if (!text) return text.error();
  return parse_spec(text.value(), c.spec_path, robot);
}

// Exit code 0 (designed, files written), 2 (an error: `fail`), 3 (sampled-data check refused
// the design), 4 (verification failed), 5 (the fixed-point ranges cannot be met in int32).
template <class Fail>
int design_and_report(const CommandLine& c, std::string& out, std::string& err, const Fail& fail) {
  const Result<Robot> loaded = load_command_line_robot(c);
  if (!loaded) return fail(loaded.error());
  const Robot& robot = loaded.value();
  const Result<Spec> parsed = load_command_line_spec(c, robot);
  if (!parsed) return fail(parsed.error());
  const Spec& spec = parsed.value();
  if (c.verify && spec.actuation_delay_periods != 0)
    return fail(ToolError{"--verify simulates the zero-order-hold loop only (its envelope argument has no delay); "
                          "the delayed CAN loop is checked by the CanClosedLoop tests"});
  const auto models = make_models(robot, spec.parameter_box);
  const Result<Bounds> bounded = compute_bounds(models, spec.q_min, spec.q_max, spec.qd_max, spec.grid_points);
  if (!bounded) return fail(bounded.error());
  const Bounds& b = bounded.value();
  Result<Design> designed = design_observer(models, robot, spec, b);
  if (!designed) return fail(designed.error());
  Design& d = designed.value();
  sampled_data_check(models, spec, b, d);
  const Result<FixedPoint> ranged = fixed_point_analysis(robot, spec, b, d);
  if (!ranged) {
    err += "nldo_design: REFUSED: " + ranged.error().message + "\n";
    return 5;
  }
  const FixedPoint& f = ranged.value();
  if (!c.quiet) out = report_text(robot, spec, b, d, f);
  // --contact: the detection gain (designed apart from the compensation gain above) and the
  // thresholds of both estimators on it; a text section and the JSON's "contact" object.
  json contact_section;
  if (!c.contact_path.empty()) {
    std::ifstream cf(c.contact_path);
    if (!cf) return fail(ToolError{c.contact_path + ": cannot open"});
    std::stringstream cs;
    cs << cf.rdbuf();
    const Result<ContactSpec> cspec = parse_contact_spec(cs.str(), c.contact_path, robot);
    if (!cspec) return fail(cspec.error());
    // The detection design: Y = y Mbar with its matrix certificate, K_i by the same criterion;
    // the scalar Y = y I designs for comparison.
    const Result<DetectionDesign> det = design_matrix_detection(models, spec, b, cspec.value());
    if (!det) return fail(det.error());
    const Result<Design> fastest = design_detection_observer(models, robot, spec, b, false);
    const Result<Design> scalar = design_detection_observer(models, robot, spec, b, true);
    ContactSpec cn = cspec.value(), cm = cspec.value();
    cn.estimator = ContactEstimator::kNldo;
    cm.estimator = ContactEstimator::kMomentum;
    if (cm.momentum_gain.size() == 0) cm.momentum_gain = det.value().momentum_gain;
    const Result<ContactThresholds> tn = derive_contact_thresholds(models, spec, b, det.value().design, cn);
    if (!tn) return fail(tn.error());
    const Result<ContactThresholds> tm = derive_contact_thresholds(models, spec, b, det.value().design, cm);
    if (!tm) return fail(tm.error());
    std::ostringstream o;
    o << std::setprecision(6) << "\n" << detection_text(det.value());
    if (scalar) o << "  for comparison, Y = y I with monotone modes: y = " << scalar.value().y(0, 0) << ", sampled rate "
                  << scalar.value().rate_sampled_lmi << " /s";
    if (fastest) o << "; unrestricted sampled_max_rate: y = " << fastest.value().y(0, 0) << ", rate "
                   << fastest.value().rate_sampled_lmi << " /s (fast mode rings)";
    o << "\n" << contact_text(tn.value()) << contact_text(tm.value());
    if (!c.quiet) out += o.str();
    contact_section = {{"detection", json::parse(detection_json(det.value()))},
                       {"detection_y", det.value().y}, {"detection_rate", det.value().rate},
                       {"scalar_y", scalar ? scalar.value().y(0, 0) : 0.0},
                       {"scalar_rate", scalar ? scalar.value().rate_sampled_lmi : 0.0},
                       {"fastest_y", fastest ? fastest.value().y(0, 0) : 0.0},
                       {"fastest_rate", fastest ? fastest.value().rate_sampled_lmi : 0.0},
                       {"nldo", json::parse(contact_json(tn.value()))},
                       {"momentum", json::parse(contact_json(tm.value()))}};
  }
  auto write_json = [&](const VerifyResult* v) {
    if (c.json_path.empty()) return true;
    std::ofstream jf(c.json_path);
    if (!jf) return false;
    if (contact_section.is_null()) {
      jf << report_json(robot, spec, b, d, f, v);
    } else {
      json j = json::parse(report_json(robot, spec, b, d, f, v));
      j["contact"] = contact_section;
      jf << j.dump(2) << "\n";
    }
    return static_cast<bool>(jf);
  };
  // Without --verify the JSON is written before the sampled-data verdict (a refused design's
  // numbers are still reported); with it, after the simulation, which it then includes.
  if (!c.verify || !d.sd_ok) {
    if (!write_json(nullptr)) return fail(ToolError{c.json_path + ": cannot write"});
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
  if (c.verify) {
    const Result<VerifyResult> verified = verify_in_simulation(models, robot, spec, b, d, c.vopt);
    if (!verified) return fail(verified.error());
    const VerifyResult& v = verified.value();
    if (!c.quiet) out += "\n" + verify_text(spec, d, v);
    if (!write_json(&v)) return fail(ToolError{c.json_path + ": cannot write"});
    if (!(v.envelope_excess <= 0.0) || !(v.envelope_excess_p <= 0.0) || !v.in_workspace ||
        v.max_velocity_ratio > 1.0 || v.faults != 0) {
      err += "nldo_design: verification FAILED (envelope, boxes or controller faults; see the report)\n";
      return 4;
    }
  }
  if (!c.header_path.empty()) {
    std::ofstream hf(c.header_path);
    if (!hf) return fail(ToolError{c.header_path + ": cannot write"});
    hf << generate_header(robot, spec, b, d, f, c.ns.empty() ? "nldo_design_" + robot.name : c.ns);
  }
  return 0;
}

}  // namespace

int run(int argc, const char* const* argv, std::string& out, std::string& err) {
  const std::string usage =
      "usage: nldo_design (--robot ROBOT.json | --urdf ARM.urdf --base LINK --tip LINK) --spec SPEC.json\n"
      "                   [--method M] [--beta B] [--nu V] [--y Y]\n"
      "                   [--period S] [--actuation-delay 0|1] [--json FILE] [--header FILE] [--namespace NS] [--quiet]\n"
      "                   [--verify [--verify-duration S] [--verify-substeps K]] [--contact CONTACT.json]\n"
      "  --contact: derive the collision-detection thresholds of the NLDO and the momentum observer\n"
      "            on a detection gain designed apart from Y (docs/design-tool.md, contact thresholds).\n"
      "  --verify: closed-loop simulation of the design (plant RK4 at K substeps per sample, default 10)\n"
      "            printing the measured convergence rate next to the designed one; exit 4 if the\n"
      "            Lyapunov envelope is violated or the run leaves the design's boxes.\n"
      "  exit codes: 0 designed, 2 error, 3 unstable at the sampled rate, 4 verification failed,\n"
      "            5 the fixed-point ranges cannot be met in int32 (the message names the quantity).\n"
      "  --actuation-delay 1: one whole period from sample to torque (CiA 402 CST, SYNC after the\n"
      "            RPDOs): the sampled-data check needs dt lambda_max(Y M^-1) < 1 instead of 2.\n";
  const auto fail = [&err](const ToolError& e) {
    err += "nldo_design: error: " + e.message + "\n";
    return 2;
  };
  const Result<CommandLine> c = parse_command_line(argc, argv, usage);
  if (!c) return fail(c.error());
  if (c.value().help) {
    out = usage;
    return 0;
  }
  // The reports serialise with nlohmann::json; a throw the inputs' checks did not foresee
  // still ends as exit code 2, not past run().
  const Result<int> code = detail::guarded("internal", [&] { return design_and_report(c.value(), out, err, fail); });
  return code ? code.value() : fail(code.error());
}

}  // namespace nldo_design
