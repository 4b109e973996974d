// nldo_design: the observer design tool (host only). Bounds (17)-(18) over a workspace box,
// the analytical gain (58), the LMI (50)/(54) solved with CSDP, the sampled-data check,
// verification of (29), fixed-point range analysis, reports and code generation.
// Host code: dynamic Eigen and std::vector are used freely. Every public function that can
// fail returns Result<T> (nldo_sim/result.hpp): a value, or a ToolError whose message names
// the file and field or the violated condition. No exception leaves these functions.
//
// Equation numbers are those of Mohammadi et al. (2013); the reference is in docs/observer.md.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "nldo_sim/result.hpp"

namespace nldo_design {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using nldo::sim::Result;
using nldo::sim::ToolError;

// ---------------------------------------------------------------------------------------------
// Robot models (dynamic size, double): M^(q), dM^/dq_k (analytical), N^(q, qd).
class DynModel {
 public:
  virtual ~DynModel() = default;
  virtual int dof() const = 0;
  virtual void mass(const VectorXd& q, MatrixXd& m) const = 0;
  virtual void dmass(const VectorXd& q, int k, MatrixXd& dm) const = 0;  // dM^/dq_k
  virtual void nonlinear(const VectorXd& q, const VectorXd& qd, VectorXd& n) const = 0;
};

enum class RobotKind { kScara, kPhantom, kChain };

struct ChainLinkJson {  // a LinkDescription in SI units (angles already in rad)
  double alpha = 0, a = 0, theta = 0, d = 0;
  bool prismatic = false;
  double axis_sign = 1, mass = 0;
  double com[3] = {0, 0, 0};
  double inertia[6] = {0, 0, 0, 0, 0, 0};  // xx yy zz xy xz yz
  double armature = 0;                      // G^2 Jm (kg m^2, kg if prismatic), on M_ii
};

struct Robot {
  std::string name;
  RobotKind kind = RobotKind::kChain;
  int n = 0;
  std::vector<std::string> joint_types;  // "revolute" / "prismatic"
  std::vector<std::string> joint_names;  // URDF joint names (empty for JSON descriptions)
  VectorXd q_min, q_max, qd_max, tau_max;
  // SCARA (Table 2): m1 m2 m3 m4 I1 I2 I3 I4 a1 a2 x1 x2 g
  std::vector<double> scara;
  // PHANToM (Table 5): central values, half-widths, l1, l2
  std::vector<double> alpha, alpha_halfwidth;
  double l1 = 0.135, l2 = 0.135;
  // chain
  std::vector<ChainLinkJson> links;
  double gravity[3] = {0, 0, -9.81};
};

// The serial chain from link `base` to link `tip` of a URDF (urdf.cpp) in modified DH: links,
// joint types and names, limits (NaN where the URDF has none: continuous joints' positions,
// missing velocity / effort), gravity (given in base-link coordinates) rotated into DH frame 0.
// An error for unsupported joints, missing inertials, a tree between base and tip.
Result<Robot> robot_from_urdf(const std::string& urdf_xml, const std::string& origin, const std::string& base,
                      const std::string& tip, const Eigen::Vector3d& gravity_base);

// Parses and validates a robot description file; an error names the field.
// "model": "urdf" takes "urdf" (a path, relative to the robot file), "base", "tip", and
// optionally "gravity" (base-link frame), "armature" (per joint) and "limits" (any of the four
// arrays, overriding the URDF's; required where the URDF has no limit).
Result<Robot> load_robot(const std::string& path);
Result<Robot> parse_robot(const std::string& json_text, const std::string& origin);

// The model at the central parameters, and (PHANToM with the uncertainty box) one model per
// vertex of the parameter box. `r` is a robot that parse_robot / robot_from_urdf returned.
std::unique_ptr<DynModel> make_model(const Robot& r);
std::vector<std::unique_ptr<DynModel>> make_models(const Robot& r, bool parameter_box);
const char* kind_name(RobotKind k);

// ---------------------------------------------------------------------------------------------
enum class Method { kAnalytical, kLmiMinGain, kLmiMaxRate, kLmiSampled, kGiven, kSampledMaxRate };
const char* method_name(Method m);

struct Spec {
  Method method = Method::kAnalytical;
  double beta = 1.0;          // required minimum rate, 1/s
  double nu = 0.0;            // cap on Y of (54), 0 = none
  double period_s = 1e-3;     // sample period
  // Whole periods from the sample to the torque it produces: 0 for the HAL's zero-order hold
  // (simulation, CAN with cycle sync_before_read), 1 for CiA 402 CST with the SYNC after the
  // RPDOs (cycle sync_after_write): the sampled-data limit is then dt lambda_max < 1, not 2.
  int actuation_delay_periods = 0;
  VectorXd q_min, q_max, qd_max, disturbance_max;
  long grid_points = 20001;   // total budget of the dense workspace grid
  long lmi_grid_points = 64;  // q samples per design round of the sampled LMI
  bool use_margin = true;     // design with the certified bounds (sampled + Lipschitz margin)
  bool parameter_box = false; // PHANToM: worst case over the Table 5 uncertainty box
  double kappa = 1.0, theta = 0.5;  // Theorem 2
  double fixed_point_margin = 2.0;
  MatrixXd y_given;           // Method::kGiven
  // computed-torque range analysis (per joint; defaults filled by finalize_spec)
  VectorXd kp, kd, e_max, ed_max, qdd_max;
};

// Parses and validates a spec file for `robot`; an error names the field.
Result<Spec> load_spec(const std::string& path, const Robot& robot);
Result<Spec> parse_spec(const std::string& json_text, const std::string& origin, const Robot& robot);

// ---------------------------------------------------------------------------------------------
struct SampledMax {  // extremum of a scalar function over the grid and its certified bound
  double sampled = 0, margin = 0, bound = 0;
  std::vector<double> lipschitz;  // per active axis
  VectorXd arg;                   // where the sampled extremum is
};

struct Bounds {
  std::vector<int> active;        // joints M^ depends on
  std::vector<long> points_per_axis;
  std::vector<double> spacing;    // grid spacing per active axis
  long grid_size = 0;
  int models = 1;
  SampledMax sigma1, sigma2, zeta;        // sigma1: min lambda(M^) (bound = sampled - margin)
  std::vector<SampledMax> dm_norm;        // max ||dM^/dq_i||, i over active
  double zeta_triangle = 0;               // sum_i max||dM^/dq_i|| qd_max_i (+ margins)
  VectorXd n_abs_max;                     // max |N^_i| over the boxes (fixed-point analysis)
  double sigma1_design() const { return sigma1.bound; }
};

Result<Bounds> compute_bounds(const std::vector<std::unique_ptr<DynModel>>& models, const VectorXd& q_min,
                              const VectorXd& q_max, const VectorXd& qd_max, long grid_points);

// Samples S of dM^/dt = sum_i dM^/dq_i qd_i at q on a grid of about `q_points` points and qd
// at every vertex of the velocity box (the LMI (51) is convex in qd, so vertices suffice), for
// every model. margin: sum_a L_a h_a / 2 with L_a the matrix Lipschitz estimate of S(q) along
// axis a (neighbour differences, as for the bounds): every S(q, qd) in the boxes lies within
// `margin` (spectral norm) of a sample.
struct SampleSet {
  std::vector<MatrixXd> mats;
  double margin = 0;
  long q_points = 0;
};
SampleSet sample_mdot(const std::vector<std::unique_ptr<DynModel>>& models, const Bounds& b,
                      const VectorXd& q_min, const VectorXd& q_max, const VectorXd& qd_max,
                      long q_points);

// ---------------------------------------------------------------------------------------------
// CSDP: min c^T x  s.t.  F0 + sum_i x_i F_i >= 0 (block diagonal). An error if a variable
// appears in no block or CSDP does not report success (infeasible, numerical failure).
struct Lmi {
  int nvars = 0;
  std::vector<int> block_sizes;
  struct Entry { int block, var, i, j; double v; };  // var 0: F0; i <= j (upper triangle)
  std::vector<Entry> entries;
  VectorXd c;
  int add_block(int size) { block_sizes.push_back(size); return static_cast<int>(block_sizes.size()) - 1; }
  void add(int block, int var, int i, int j, double v);  // symmetric: stores (min, max)
};
struct LmiSolution { int code = -1; VectorXd x; double objective = 0; };  // code: CSDP's (0 or 3)
Result<LmiSolution> solve_lmi(const Lmi& lmi);

// ---------------------------------------------------------------------------------------------
struct Design {
  Method method = Method::kAnalytical;
  MatrixXd y, x, gamma;             // Y, X = Y^-1, Gamma (= gamma I)
  double s = 0;                     // Y >= s I imposed
  double gamma_scalar = 0;
  double rate_designed = 0;         // what the formulation guarantees
  double rate_verified = 0;         // from (29) checked at samples (or with zeta for uniform)
  double rate_certified = 0;        // verified minus the sampling margin
  double min_29_eig = 0;            // min_k lambda_min(X + X^T - X^T S_k X) - gamma
  long verified_samples = 0;
  int lmi_solves = 0, cut_rounds = 0;
  long lmi_samples = 0;
  double y_norm = 0, x_norm = 0;
  double analytical_y = 0;          // (58) with the bounds used
  double noise_gain = 0;            // ||Y|| / sigma1
  double ball_radius = 0;           // Theorem 2
  double rate_theorem2 = 0;
  // sampled-data check
  double sd_lambda_max = 0;         // max over grid of max |lambda(Y M^-1)| (sampled)
  double sd_bound = 0;              // certified: lambda_max(Y)/sigma1 (symmetric Y >= 0)
  double sd_limit = 0;              // 2 / dt (1 / dt with one period of actuation delay)
  double sd_dt_lambda_limit = 2;    // 2, or 1 with one period of actuation delay
  double sd_multiplier = 0;         // worst 1 - dt lambda (the ringing mode)
  double sd_spectral_radius = 0;    // max rho(I - dt Y M^-1)
  bool sd_ok = false;
  // Guaranteed rate of the SAMPLED observer (forward Euler at dt, exact model): the one-step
  // change of W = e' X' M X e is -dt e'[X + X' - X' Mdot X - dt c]e with
  // c = 1/sigma1 + 2 g zeta ||X||^2 + dt g^2 zeta ||X||^2, g = ||Y|| / sigma1 (the terms of
  // order dt^2 that the continuous (31) drops), so W_{k+1} <= (1 - 2 r dt) W_k with
  // r = (gamma - dt c) / (2 sigma2 ||X||^2), gamma the certified Gamma of (29).
  double rate_sampled_data = 0;
  // Discrete-time Lyapunov certificate of the sampled error (sampled_rate.cpp; symmetric Y > 0).
  // e+ = A(q) e, A = I - dt Y M^-1 (with one period of delay: xi = [e; e-], A = [[I, -dt L],
  // [I, 0]], L = Y M^-1). The congruence by X^(1/2) turns Y M^-1 into S = Y^(1/2) M^-1 Y^(1/2),
  // eig(S) in [mu_min, mu_max] = [lambda_min(Y)/sigma2, lambda_max(Y)/sigma1] for every q; a P
  // of the form P2 (x) X (P2 of size 1, or 2 with the delay) commutes with the eigenvectors of
  // S, so A' P A <= rho^2 P for all q holds iff the small LMI holds at mu_min and mu_max (it is
  // affine in mu after a Schur complement). CSDP finds P2 for fixed rho, bisection the least
  // rho: ||e_k||_P <= rho^k ||e_0||_P however q moves, i.e. the rate -ln(rho) / dt.
  bool sl_valid = false;            // Y symmetric positive definite: the certificate applies
  double sl_mu_min = 0, sl_mu_max = 0;
  double sl_rho = 0;                // certified contraction per period in the P norm
  double sl_spectral_lower = 0;     // max over the two vertices of rho(A2): no P can do better
  MatrixXd sl_p2;                   // 1 x 1, or 2 x 2 with the delay (P = P2 (x) X)
  int sl_lmi_solves = 0;
  double rate_sampled_lmi = 0;      // -ln(sl_rho) / dt (negative: no guarantee)
  // A full-matrix certificate (sampled_matrix_certificate; the contact detection design): P with
  // ||A(q_s)||_P <= sl_rho at the sampled q_s. Empty: P = P2 (x) X as above.
  MatrixXd sl_p;
};

// Closed-loop simulation of the designed observer (verify.cpp): the plant is the model itself
// (M^ = M) integrated with RK4 under a zero-order hold, a computed-torque controller tracks a
// sinusoid inside the workspace and velocity boxes, a constant disturbance acts from t = 0,
// and the core's JointController / DisturbanceObserver run at dt with the designed Y.
struct VerifyOptions {
  double duration_s = 0;              // 0: clamp(8 / beta, 1.5, 5) s
  int substeps = 10;                  // plant RK4 steps per sample: 10 kHz at 1 kHz
  double disturbance_fraction = 0.1;  // tau_d,i = +-fraction * torque_max_i (alternating)
  double y_scale = 1.0;               // observer runs with y_scale * Y; envelope stays Y's
  double kp = 400.0, kv = 40.0;       // CTC gains (1/s^2, 1/s)
};
struct VerifyResult {
  double rate_certified = 0;   // continuous-time guarantee of the design
  double rate_sampled = 0;     // discrete-time guarantee used by the envelope
  double rate_sampled_lmi = 0; // discrete-time Lyapunov (P) guarantee, Design::rate_sampled_lmi
  bool w_envelope = false;     // the W envelope was checked (rate_sampled > 0)
  bool p_envelope = false;     // the P envelope was checked (rate_sampled_lmi > 0)
  double envelope_excess_p = 0;  // max_k (||e_k||_P - envp_k) / ||e_0||_P; <= 0: inside
  double rate_measured_p = 0;  // least-squares slope of -ln ||e||_P over the decay window
  double floor_p = 0;          // asymptotic ||e||_P floor of the P envelope
  double rate_measured = 0;    // least-squares slope of -ln sqrt(W) over the decay window
  double rate_worst = 0;       // min over the window (t >= 0.05 s) of -ln(sqrt(W_k / W_0)) / t_k
  double error_rate_measured = 0;  // the same fit for ||tau_d - tau_d^||
  double envelope_excess = 0;  // max_k (sqrt(W_k) - env_k) / sqrt(W_0); <= 0: inside
  double floor = 0;            // asymptotic sqrt(W) floor of the envelope (sampling residual)
  double max_residual = 0;     // max ||e_k|| of the sampled recursion (N m)
  double sqrt_w0 = 0, sqrt_w_final = 0, error0 = 0, error_final = 0;
  double max_velocity_ratio = 0;   // max_i |qd_i| / qd_max_i over every RK4 stage
  bool in_workspace = true;        // q stayed in the spec's box at every RK4 stage
  long samples = 0, window_samples = 0;
  unsigned faults = 0;             // controller steps that returned an error
  double duration_s = 0;
};
Result<VerifyResult> verify_in_simulation(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                                          const Spec& spec, const Bounds& b, const Design& d,
                                          const VerifyOptions& o);
std::string verify_text(const Spec& s, const Design& d, const VerifyResult& v);

// The chain range certificate (chain_fixed_point.cpp): nldo::analysis::certify_chain over the
// spec's workspace x velocity box, split into splits^N sub-boxes, at the finest Q<F> (F <=
// max_frac_bits) whose range holds margin x every value the chain's CRBA / RNEA code forms.
struct ChainRanges {
  struct Item { std::string name; double bound; };
  bool present = false;  // the robot is a SerialChain
  int splits = 0;
  long boxes = 0;
  int frac_bits = 0;     // 0: no Q<F> of int32 holds the ranges (items are at F = 1)
  std::vector<Item> items;  // trig, origins, composites, link force / moment, M^, N^
  double max_magnitude = 0;  // every value formed, rounding error included
  double mass_matrix_err_lsb = 0, nonlinear_effects_err_lsb = 0;
};
ChainRanges certify_chain_ranges(const Robot& robot, const Spec& spec, int max_frac_bits);

// The whole-step certificate (chain_fixed_point.cpp): nldo::analysis::certify_step, the
// model, the computed torque and the observer's update on intervals over the workspace box
// (3 pieces per joint M^ depends on, each halved min_bisections times and further while the
// LDL^T is not certified, up to bisections) with qd, tau, z, the references and the tracking
// errors over their boxes; F is the finest whose range holds margin x every value formed.
struct StepRanges {
  bool present = false;   // a SerialChain (LDL^T) or the SCARA (its closed-form solver)
  long boxes = 0, leaves = 0, unfactored = 0;
  int bisections = 0, min_bisections = 0;
  int frac_bits = 0;      // 0: no Q<F> of int32 holds the ranges (items are at F = 1)
  std::vector<ChainRanges::Item> items;  // nldo::analysis::StepQuantity, in that order
  double max_magnitude = 0;  // every value formed, rounding error included
};
StepRanges certify_step_ranges(const Robot& robot, const Spec& spec, const Bounds& b, const Design& d);

struct FixedPoint {
  struct Item { std::string name; double bound; };
  std::vector<Item> items;     // norm bounds: decide F only for a model without a step certificate
  double max_bound = 0;
  int observer_frac_bits = 0;  // the finest F the norm bounds allow
  int frac_bits = 0;           // the format: the step certificate's (else the norm bounds')
  double range = 0, resolution = 0;
  ChainRanges chain;
  StepRanges step;
};

// Designs Y for the spec from the bounds; an error when infeasible.
Result<Design> design_observer(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                               const Spec& spec, const Bounds& b);
// Largest gamma with (29) at the samples: min_k lambda_min(X + X^T - X^T S_k X).
double min_29(const MatrixXd& x, const std::vector<MatrixXd>& samples);
void sampled_data_check(const std::vector<std::unique_ptr<DynModel>>& models, const Spec& spec,
                        const Bounds& b, Design& d);
// The discrete-time certificate of Design::rate_sampled_lmi (called by sampled_data_check).
void sampled_rate_certificate(const Spec& spec, const Bounds& b, Design& d);
// Method::kSampledMaxRate: Y = y I with the largest certified sampled rate (y <= nu if given).
Result<double> sampled_max_rate_gain(const Spec& spec, const Bounds& b, int n, int* lmi_solves);
// eig(A M^-1) for symmetric A and M > 0 (real), ascending; empty if M is not positive definite.
VectorXd generalized_eigenvalues(const MatrixXd& a, const MatrixXd& m);
// A common P > 0 with A_s' P A_s <= rho^2 P for the matrices `all` (e.g. I - dt Y M^-1(q_s)):
// CSDP on `vertices` with bisection on rho (to tol), then the best-conditioned P at rho relaxed
// towards 1 where that lowers c / (1 - rho) (c = sqrt(cond P), the thresholds' tracking
// factor), then every matrix of `all` checked with that P; while some exceed it (and rounds
// remain) the worst 8 join the vertices and it is solved again. rho is what P gives over `all`.
struct MatrixCertificate {
  double rho_least = 1e300;    // least rho of the bisection on the final vertices
  double spectral_lower = 0;   // max spectral radius over the vertices: no P gives less
  double rho = 1e300;          // max over `all` of ||A_s||_P for the returned P
  double rho_all = 1e300;      // the same before the last cut round's decision (diagnostic)
  double coupling = 0;         // sqrt(cond P)
  double relax = 0;            // the LMI's rho = rho_least + relax (1 - rho_least)
  MatrixXd p;                  // lambda_min(P) = 1
  int vertices = 0, cut_rounds = 0, solves = 0;
};
MatrixCertificate sampled_matrix_certificate(const std::vector<MatrixXd>& vertices, const std::vector<MatrixXd>& all,
                                             double tol, int cut_rounds);
Result<FixedPoint> fixed_point_analysis(const Robot& robot, const Spec& spec, const Bounds& b, const Design& d);

std::string report_text(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f);
// `v`: the simulation check's result, when it ran (--verify).
std::string report_json(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f,
                        const VerifyResult* v = nullptr);
std::string generate_header(const Robot& r, const Spec& s, const Bounds& b, const Design& d,
                            const FixedPoint& f, const std::string& ns);

// The whole tool; returns the exit code. Messages go to out / err.
int run(int argc, const char* const* argv, std::string& out, std::string& err);

}  // namespace nldo_design
