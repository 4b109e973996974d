// nldo_design: the observer design tool (host only). Bounds (17)-(18) over a workspace box,
// the analytical gain (58), the LMI (50)/(54) solved with CSDP, the sampled-data check,
// verification of (29), fixed-point range analysis, reports and code generation.
// Host code: dynamic Eigen, std::vector and exceptions (DesignError) are used freely.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace nldo_design {

using Eigen::MatrixXd;
using Eigen::VectorXd;

// Every user-facing failure: a bad file, an infeasible or unsafe design. what() names the
// field or the violated condition.
struct DesignError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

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
};

struct Robot {
  std::string name;
  RobotKind kind = RobotKind::kChain;
  int n = 0;
  std::vector<std::string> joint_types;  // "revolute" / "prismatic"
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

// Parses and validates a robot description file. Throws DesignError naming the field.
Robot load_robot(const std::string& path);
Robot parse_robot(const std::string& json_text, const std::string& origin);

// The model at the central parameters, and (PHANToM with the uncertainty box) one model per
// vertex of the parameter box.
std::unique_ptr<DynModel> make_model(const Robot& r);
std::vector<std::unique_ptr<DynModel>> make_models(const Robot& r, bool parameter_box);
const char* kind_name(RobotKind k);

// ---------------------------------------------------------------------------------------------
enum class Method { kAnalytical, kLmiMinGain, kLmiMaxRate, kLmiSampled, kGiven };
const char* method_name(Method m);

struct Spec {
  Method method = Method::kAnalytical;
  double beta = 1.0;          // required minimum rate, 1/s
  double nu = 0.0;            // cap on Y of (54), 0 = none
  double period_s = 1e-3;     // sample period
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

Spec load_spec(const std::string& path, const Robot& robot);
Spec parse_spec(const std::string& json_text, const std::string& origin, const Robot& robot);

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

Bounds compute_bounds(const std::vector<std::unique_ptr<DynModel>>& models, const VectorXd& q_min,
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
// CSDP: min c^T x  s.t.  F0 + sum_i x_i F_i >= 0 (block diagonal). Returns false if CSDP does
// not report success (infeasible, numerical failure).
struct Lmi {
  int nvars = 0;
  std::vector<int> block_sizes;
  struct Entry { int block, var, i, j; double v; };  // var 0: F0; i <= j (upper triangle)
  std::vector<Entry> entries;
  VectorXd c;
  int add_block(int size) { block_sizes.push_back(size); return static_cast<int>(block_sizes.size()) - 1; }
  void add(int block, int var, int i, int j, double v);  // symmetric: stores (min, max)
};
struct LmiResult { bool ok = false; int code = -1; VectorXd x; double objective = 0; };
LmiResult solve_lmi(const Lmi& lmi);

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
  double sd_limit = 0;              // 2 / dt
  double sd_multiplier = 0;         // worst 1 - dt lambda (the ringing mode)
  double sd_spectral_radius = 0;    // max rho(I - dt Y M^-1)
  bool sd_ok = false;
};

struct FixedPoint {
  struct Item { std::string name; double bound; };
  std::vector<Item> items;
  double max_bound = 0;
  int frac_bits = 0;
  double range = 0, resolution = 0;
};

// Designs Y for the spec from the bounds; throws DesignError when infeasible.
Design design_observer(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                       const Spec& spec, const Bounds& b);
// Largest gamma with (29) at the samples: min_k lambda_min(X + X^T - X^T S_k X).
double min_29(const MatrixXd& x, const std::vector<MatrixXd>& samples);
void sampled_data_check(const std::vector<std::unique_ptr<DynModel>>& models, const Spec& spec,
                        const Bounds& b, Design& d);
FixedPoint fixed_point_analysis(const Robot& robot, const Spec& spec, const Bounds& b, const Design& d);

std::string report_text(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f);
std::string report_json(const Robot& r, const Spec& s, const Bounds& b, const Design& d, const FixedPoint& f);
std::string generate_header(const Robot& r, const Spec& s, const Bounds& b, const Design& d,
                            const FixedPoint& f, const std::string& ns);

// The whole tool; returns the exit code. Messages go to out / err.
int run(int argc, const char* const* argv, std::string& out, std::string& err);

}  // namespace nldo_design
