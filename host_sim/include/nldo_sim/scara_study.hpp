// The SCARA pick-and-place study of section 5 as a library (host_sim/src/scara_study.cpp; the
// loop itself is the shared study runner, nldo_sim/study_runner.hpp), plus the command-line
// parser of nldo_scara_study (host_sim/src/scara_study_cli.cpp; here so that tests call it).
//
// Loop per sample k (period dt, default 1 ms), run by the firmware's ControlLoop over the
// simulation backend (the same loop code as on a joint controller): measure (optional encoder
// quantisation and seeded Gaussian noise) -> validity checks -> JointController::step (computed
// torque (62), Kp = 2I, Kv = 1.5I, u = tau_ctc - tau_d^, torque limits) -> write; the plant
// (StickSlipPlant: RK4, `substeps` >= 10 per sample, ZOH torque, coupled stick-slip friction
// (63), payload (64)) advances one period under the held torque.
// Logged per sample: t, q (true), q_ref, tau_d (true: friction + J^T F as in (64), at the plant
// state at t_k under the torque applied from t_k; for a stuck joint the friction is its holding
// torque), tau_d^, u. RMS over 0 <= t <= T (errata) of q_ref - q (Table 3) and tau_d - tau_d^
// (Table 4).
//
// Cases: kNone (CTC alone); kLiuPeng (kSeparateModel, M^ = diag(95.8 / K), N^ of the SCARA,
// Y = y I, so L = Y M^-1 = (y / 95.8) K, = K at the paper's y); kNldo (kSharedModel, M^ = M of
// the controller's SCARA model, Y = y I).
//
// Scalars: the controller and observer run in `Scalar` (double, float or the fixed-point
// StudyFixed = Q16.16); the plant, the friction, the reference generator and the log stay in
// double. The measurement is converted to Scalar (round to nearest) at the controller input and
// the torque command back to double (exact for Q, exact for float) at the plant input, as on
// the target. The Q arithmetic counters are reset at the start of the loop and read at the end
// (a saturation inside a step also makes the controller fault, which stops the run).
//
// Divergence: the run stops at the first sample where q or tau_d^ is non-finite or beyond its
// bound, the controller reports a fault, or the plant state becomes non-finite; the result
// carries the verdict, the time and a message, and no RMS values.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "nldo/fixed.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/types.hpp"
#include "nldo/model/scara.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/result.hpp"
#include "nldo_sim/study_result.hpp"

namespace nldo::sim {

enum class StudyCase : std::uint8_t { kNone, kLiuPeng, kNldo };

inline const char* case_name(StudyCase c) {
  switch (c) {
    case StudyCase::kNone: return "none";
    case StudyCase::kLiuPeng: return "liu-peng";
    case StudyCase::kNldo: return "nldo";
  }
  return "unknown";
}

// The fixed-point format of the study: Q16.16 (range +-32768, 1 LSB = 1.53e-5). Chosen because
// the whole manoeuvre runs with zero saturations in it (the largest magnitude in the step is
// Y qd, about 30, against 32768: three decades of headroom; see the test) and its resolution is
// far below the encoder-level errors of the study. Q16.16 is also what the firmware benchmarks.
using StudyFixed = fixed::Q<16>;

using study::ScalarKind;

inline const char* scalar_name(ScalarKind s) { return study::scalar_name(s, "q16"); }

template <class Scalar>
constexpr ScalarKind scalar_kind() {
  if constexpr (std::is_same_v<Scalar, double>) return ScalarKind::kDouble;
  else if constexpr (std::is_same_v<Scalar, float>) return ScalarKind::kFloat;
  else {
    static_assert(std::is_same_v<Scalar, StudyFixed>, "the study runs in double, float or StudyFixed");
    return ScalarKind::kFixed;
  }
}

// The paper's values (Tables 3 and 4).
struct PaperTables {
  static constexpr double kPosition[3][4] = {{9.11e-2, 2.38e-1, 5.92e-2, 3.29e-1},
                                             {3.70e-2, 3.06e-2, 4.91e-3, 3.51e-2},
                                             {3.39e-2, 2.14e-2, 3.89e-3, 2.87e-2}};
  // Row 0 (no DOB) is not in the paper.
  static constexpr double kDisturbance[3][4] = {{0, 0, 0, 0},
                                                {2.85e-1, 1.61e-1, 9.74e-2, 1.31e-2},
                                                {2.68e-1, 1.08e-1, 9.63e-2, 4.61e-3}};
};

struct StudyOptions {
  StudyCase study_case = StudyCase::kNldo;
  double period_s = 1e-3;       // controller/observer sample period
  int substeps = 10;            // plant RK4 substeps per sample (>= 10: 10 kHz at 1 ms)
  double duration_s = 10.0;     // T of (65); RMS over 0 <= t <= T
  double settle_s = 0.0;        // extra simulated time after T (logged, not in the RMS)
  double y = 95.8;              // Y = y I for both observers
  double payload_n = 2.0;       // weight at the end effector, N
  // Measurement: encoder quantisation (0 = off) of the positions, counts per revolution; the
  // prismatic joint is taken on a screw of `prismatic_lead_m` metres per revolution.
  double quantization_counts = 0.0;
  double prismatic_lead_m = 0.01;
  double noise_std = 0.0;           // Gaussian position noise, rad or m (before quantisation)
  double velocity_noise_std = 0.0;  // Gaussian velocity noise, rad/s or m/s
  std::uint64_t seed = 12345;       // fixed seed: runs are reproducible
  Vec<double, 4> torque_limit = Vec<double, 4>::Constant(std::numeric_limits<double>::infinity());
  // Plant lumped parameters p1..p5 = controller's x model_error(i) (1 = exact model).
  Vec<double, 5> model_error = Vec<double, 5>::Ones();
  bool friction = true;             // false: payload only (for tests)
  double q_bound = 10.0;            // |q| beyond this (rad or m) = diverged
  double tau_hat_bound = 1e4;       // |tau_d^| beyond this (N.m or N) = diverged
  // Sampled-data instability detector. Above the limit dt lambda_max(Y M^-1) < 2 the loop
  // rings at the Nyquist rate (tau_d^ alternating sample to sample); with stick-slip friction
  // the growth is stopped by the friction nonlinearity in a bounded limit cycle (y = 120: about
  // +-13 N.m on joint 4 while the true disturbance is 0.1-0.7 N.m), so |tau_d^| alone need not
  // exceed any bound. The detector takes a_k = |tau^_k - 2 tau^_{k-1} + tau^_{k-2}| / 4 per
  // joint (the amplitude of a (-1)^k component; 0 for anything slower), its RMS over a sliding
  // window, and declares instability when that exceeds `ringing_bound` (0 disables).
  double ringing_bound = 0.5;       // N.m or N
  double ringing_window_s = 0.1;
  bool keep_log = true;
  std::function<void(double)> progress;  // called with the fraction done (host only)
};

using SampleLog = study::SampleRow<4>;

// The runner's record (study_result.hpp) with the case, the scalar and the ringing detector's
// figure.
struct StudyResult : study::RunRecord<4> {
  StudyCase study_case = StudyCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  Vec<double, 4> max_ringing = Vec<double, 4>::Zero();  // max windowed Nyquist-rate RMS of tau_d^
};

// Liu & Peng's published gain K (section 5) and the y it was derived with (errata).
inline Vec<double, 4> liu_peng_k() { return (Vec<double, 4>() << 11.60, 38.17, 23.95, 159.67).finished(); }
inline constexpr double kLiuPengY = 95.8;

// Returns an empty string if the options are valid, else what is wrong.
Status validate(const StudyOptions& o);

namespace detail {

// The plant's lumped parameters p1..p5 scaled by s (StudyOptions::model_error).
model::ScaraLumped scaled_lumped(const model::ScaraLumped& p, const Vec<double, 5>& s);

// |u_i| limits in Scalar: an infinite limit (the default: none) becomes the largest value of
// the scalar (for Q that is Q::highest(), set without a saturating conversion).
template <class Scalar>
Vec<Scalar, 4> limit_to(const Vec<double, 4>& limit) {
  Vec<Scalar, 4> r;
  for (int i = 0; i < 4; ++i)
    r(i) = std::isfinite(limit(i)) ? from_double<Scalar>(limit(i)) : std::numeric_limits<Scalar>::max();
  return r;
}

}  // namespace detail

// Runs one case with the controller and observer in Scalar (double, float or StudyFixed).
// Invalid options give an unstable result with the reason in `message`.
template <class Scalar = double>
StudyResult run_scara_study(const StudyOptions& o);
extern template StudyResult run_scara_study<double>(const StudyOptions&);
extern template StudyResult run_scara_study<float>(const StudyOptions&);
extern template StudyResult run_scara_study<StudyFixed>(const StudyOptions&);

// The same, with the scalar chosen at run time.
StudyResult run_scara_study(ScalarKind scalar, const StudyOptions& o);

// Closed-loop agreement of a run in another scalar with the double run of the same case:
// per joint, the largest |x - x_double| over the samples both runs logged. In the closed loop
// the plant feeds back, so these include the divergence of the two trajectories, not only
// the arithmetic error of one step (for that, see replay_against_log).
struct Agreement {
  StudyCase study_case = StudyCase::kNldo;
  ScalarKind scalar = ScalarKind::kFloat;
  std::size_t samples = 0;
  bool complete = false;  // both runs logged the same number of samples
  Vec<double, 4> max_tau_hat_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_u_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_q_diff = Vec<double, 4>::Zero();
};

Agreement compare_runs(const StudyResult& reference, const StudyResult& r);

// Per-sample replay: the controller's arithmetic in Scalar on exactly the inputs the double
// run saw (its measured q, qd, the reference at t_k) with the observer fed the torque the double
// run applied, compared with the double run's tau_d^ and u at each sample. The plant does not
// feed back, so the difference is the arithmetic error alone and can be bounded from the
// format's step (tests/sim/test_scara_study.cpp). Torque limits are not applied (the study's
// default has none).
struct ReplayAgreement {
  std::size_t samples = 0;
  Vec<double, 4> max_tau_hat_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_u_diff = Vec<double, 4>::Zero();
  Vec<double, 4> max_abs_qd = Vec<double, 4>::Zero();       // inputs seen (for the bound's premises)
  Vec<double, 4> max_abs_tau_hat = Vec<double, 4>::Zero();
  std::uint32_t saturations = 0;  // Q events during the replay
  bool ok = true;
  std::string message;
};

template <class Scalar>
ReplayAgreement replay_against_log(const StudyOptions& o, const std::vector<SampleLog>& log);
extern template ReplayAgreement replay_against_log<float>(const StudyOptions&, const std::vector<SampleLog>&);
extern template ReplayAgreement replay_against_log<StudyFixed>(const StudyOptions&, const std::vector<SampleLog>&);

// ---------------------------------------------------------------------------------------------
// Command line of nldo_scara_study.

// The common options (study_cli.hpp: --out, --no-plots, --quiet, --duration, --period-us,
// --substeps, --help) and the study's own.
struct CliOptions : study::CommonOptions {
  CliOptions() { out_dir = "out/scara"; }
  std::vector<StudyCase> cases{StudyCase::kNone, StudyCase::kLiuPeng, StudyCase::kNldo};
  // double first: it is the reference the other scalars are compared with (and is always run
  // when another scalar is asked for).
  std::vector<ScalarKind> scalars{ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
  StudyOptions study{};
};

std::string cli_usage();
// The options, or an error naming the option and what its value must be.
Result<CliOptions> parse_cli(int argc, const char* const* argv);

}  // namespace nldo::sim
