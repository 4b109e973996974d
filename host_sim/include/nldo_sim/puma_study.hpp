// The PUMA 560 study: a 6-DOF arm with drives under computed torque with the proposed NLDO at
// its designed gain, against no DOB and a linear DOB, with the controller in double, float and
// the certified fixed-point format. A library (host_sim/src/puma_study.cpp; the loop itself is
// the shared study runner, nldo_sim/study_runner.hpp), plus the command-line parser of
// nldo_puma_study (host_sim/src/puma_study_cli.cpp; here so that tests call it).
//
// Loop per sample k (period dt, default 1 ms), run by the firmware's ControlLoop over the
// simulation backend: measure (exact q, qd) -> validity checks -> JointController::step in the
// chosen scalar (computed torque (62), Kp = 100 I, Kv = 20 I: 10 rad/s, critically damped;
// u = tau_ctc - tau_d^) -> the double plant (nldo_sim/puma_plant.hpp: the arm with drives, a
// 2 kg payload and joint friction the controller does not know; RK4, `substeps` per sample,
// ZOH torque) advances one period. The controller's model is the arm with drives
// (model::puma560_with_drives_description()) as a SerialChain<6, Scalar>.
// Logged per sample: t, q, q_ref, tau_d (the lumped disturbance (15) relative to the nominal
// model, puma_plant.hpp), tau_d^, u. RMS over 0 <= t <= T of q_ref - q and tau_d - tau_d^.
//
// The gain: Y = 23.2 I is the design tool's design for the PUMA with drives
// (host_sim/design/robots/puma560.json + specs/puma560_beta2.json: LMI min gain for the rate
// beta = 2 /s over the joint-limit workspace at 1 kHz; equal to (58); dt lambda_max(Y M^-1) =
// 0.128 over the workspace; docs/design-tool.md).
//
// Cases:
//  kNone       CTC alone.
//  kLinearDob  a linear DOB: the constant diagonal inertia M^ = diag M(q = 0) of the nominal
//              model (model::ConstantInertia) with the same Y, so L = Y M^-1 is a constant
//              diagonal gain (special_cases.hpp: the conventional DOB's L = diag{1/(x_i m_i)}
//              with X = Y^-1). N^ is the model's, as in the CTC: with N^ = 0 (the conventional
//              DOB's) the observer estimates tau_d - N and u = tau_ctc - tau_d^ cancels N twice
//              (docs/studies.md, the PHANToM study's Katsura case). What it leaves out is the
//              configuration-dependent inertia, so tau_d^ misses (M(q) - diag M(0)) qdd.
//  kNldo       the proposed observer, Y = y I, M^ = M, N^ = N of the controller's model
//              (shared terms).
//
// The fixed-point format: Q<20> (Q11.20, range +-2048, 1 LSB = 9.5e-7), the format
// analysis::choose_chain_frac_bits certifies for the PUMA with drives (margin 2 over every
// intermediate of the chain's CRBA/RNEA in the joint-limit box, velocities within their
// limits; docs/fixed-point.md). The study counts the samples where the plant left that box
// (box_violations): the certificate holds only inside it.
//
// Divergence: the run stops at the first sample where the controller faults (e.g. fixed-point
// saturation), |tau_d^| exceeds its bound, |q_ref - q| exceeds e_bound or the state is
// non-finite.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

#include "nldo/core/types.hpp"
#include "nldo/fixed.hpp"
#include "nldo_sim/puma_plant.hpp"
#include "nldo_sim/study_cli.hpp"
#include "nldo_sim/result.hpp"
#include "nldo_sim/study_result.hpp"

namespace nldo::sim::puma {

inline constexpr int kFixedFracBits = 20;
using Fixed = fixed::Q<kFixedFracBits>;

// The design tool's gain for the PUMA with drives (see the header comment).
inline constexpr double kDesignedY = 23.2;

enum class PumaCase : std::uint8_t { kNone, kLinearDob, kNldo };
using study::ScalarKind;

inline const char* case_name(PumaCase c) {
  switch (c) {
    case PumaCase::kNone: return "none";
    case PumaCase::kLinearDob: return "linear-dob";
    case PumaCase::kNldo: return "nldo";
  }
  return "unknown";
}

inline const char* scalar_name(ScalarKind s) { return study::scalar_name(s, "q20"); }

struct PumaOptions {
  PumaCase study_case = PumaCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  double period_s = 1e-3;   // controller/observer sample period (1 kHz)
  int substeps = 10;        // plant RK4 substeps per sample (>= 10: >= 10 kHz)
  double duration_s = 5.0;  // T; RMS over 0 <= t <= T (the manoeuvre, then holding)
  double manoeuvre_s = kManoeuvreS;
  double kp = 100.0, kv = 20.0;  // (62)
  double y = kDesignedY;         // Y = y I, both observers
  Payload payload{};
  bool friction = true;
  double e_bound = 0.5;        // |q_ref - q| beyond this (rad) = diverged
  double tau_hat_bound = 1e3;  // |tau_d^| beyond this (N.m) = diverged
  bool keep_log = true;
  std::function<void(double)> progress;  // fraction done (host only)
};

using SampleLog = study::SampleRow<6>;

// The runner's record (study_result.hpp) with the case, the scalar and this study's
// supervision figures.
struct PumaResult : study::RunRecord<6> {
  PumaCase study_case = PumaCase::kNldo;
  ScalarKind scalar = ScalarKind::kDouble;
  double dt_lambda_max = 0.0;       // max over the samples of dt lambda_max(Y M^-1) (0: no DOB)
  std::size_t box_violations = 0;   // samples with q or qd outside the description's limits
  double max_velocity_ratio = 0.0;  // max over samples and joints of |qd_i| / qd_max_i
};

// diag M(q = 0) of the nominal model: the linear DOB's constant inertia.
Vec6 linear_dob_inertia();

// "" if the options are valid, else what is wrong.
Status validate(const PumaOptions& o);

// Runs one case with the controller in Scalar, whatever o.scalar says.
template <class Scalar>
PumaResult run_puma_study_in(const PumaOptions& o);
extern template PumaResult run_puma_study_in<double>(const PumaOptions&);
extern template PumaResult run_puma_study_in<float>(const PumaOptions&);
extern template PumaResult run_puma_study_in<Fixed>(const PumaOptions&);

// Runs one case in the scalar of o.scalar. Invalid options give an unstable result with the
// reason in `message`.
PumaResult run_puma_study(const PumaOptions& o);

// Agreement of a float / fixed run with the double run of the same case (closed loop: each
// scalar drives its own plant, so this includes the trajectories' divergence).
struct Agreement {
  double max_tau_hat_diff = 0.0;         // max_k max_i |tau_d^ - tau_d^_double|, N.m
  double max_u_diff = 0.0;               // same for u
  Vec6 rms_position_rel = Vec6::Zero();  // |RMS - RMS_double| / RMS_double
  Vec6 rms_disturbance_rel = Vec6::Zero();
};

Agreement agreement(const PumaResult& r, const PumaResult& ref);

// ---------------------------------------------------------------------------------------------
// Command line of nldo_puma_study.

// The common options (study_cli.hpp: --out, --no-plots, --quiet, --duration, --period-us,
// --substeps, --help) and the study's own.
struct CliOptions : study::CommonOptions {
  CliOptions() { out_dir = "out/puma"; }
  std::vector<PumaCase> cases{PumaCase::kNone, PumaCase::kLinearDob, PumaCase::kNldo};
  // double first: it is the reference the other scalars are compared with (and is always run
  // when another scalar is asked for).
  std::vector<ScalarKind> scalars{ScalarKind::kDouble, ScalarKind::kFloat, ScalarKind::kFixed};
  PumaOptions study{};
};

std::string cli_usage();
// The options, or an error naming the option and what its value must be.
Result<CliOptions> parse_cli(int argc, const char* const* argv);

}  // namespace nldo::sim::puma
