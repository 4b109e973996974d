// The contact study (nldo_contact_study): collision detection and sensorless force estimation
// with the NLDO and the generalized-momentum observer on the same samples, for the SCARA of
// section 5 and the PUMA 560 with drives (docs/contact-study.md).
//
// Rig per run (period T = 1 ms, plant RK4 at `substeps` per sample, ZOH torque):
//  - plant: the arm's chain (model::scara_chain_description, model::puma560_with_drives_
//    description) with its dynamic parameters (masses, inertias, armature) scaled by 1 + d,
//    |d| <= model_error, a payload 0..max on the last link, smooth joint friction
//    s (F_c tanh(qd / 0.01) + F_v qd), s in [0.5, 1], and the contact force of an obstacle;
//  - measurement: q rounded to the encoder step after a bounded uniform noise, qd the backward
//    difference of the measured q;
//  - controller: computed torque on the nominal chain with the compensation NLDO at the
//    designed gain (PUMA 23.2 I; SCARA 30 I: the paper's 95.8 I diverges with a measured
//    velocity, contact_study.cpp), u = M^ (qdd_r + Kv e' + Kp e) + N^ - tau_d^;
//  - estimators, all on (q_m, qd_m, u) of the same sample: the detection NLDO (the design
//    tool's matrix detection gain Y = y Mbar, contact_thresholds.hpp) and the momentum observer
//    (RecursiveChainMomentumModel, K_i by the same criterion: the least gains whose latency
//    bound for 3x the threshold is within the target), each with a CollisionDetector on the
//    thresholds the design tool derives for it;
//  - reference: a minimum-jerk move between two random configurations and back (a reversal),
//    peak speed 0.9 of the design's velocity box on the leading joint, after a hold of the
//    estimators' arming time.
// Free runs: no obstacle. Contact runs: an impact (a stiff spring-damper ball touching the path
// of a point of a random link at a random time at speed; reflex hold u = N^(q, 0) at
// the NLDO's collision onset) or a slow push (a force ramp at the last link's point while the
// arm holds its goal; monitoring only), alternating.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "nldo_sim/result.hpp"
#include "nldo_sim/study_cli.hpp"

namespace nldo::sim::contact_study {

enum class Arm : std::uint8_t { kScara, kPuma };
const char* arm_name(Arm a);

// 0: NLDO, 1: the project's momentum observer, 2: KDL's ChainExternalWrenchEstimator (PUMA,
// when the study is built with orocos_kdl; StudyResult::estimators says how many ran).
inline constexpr int kEstimators = 3;
inline constexpr int kKdl = 2;
inline constexpr double kExcessWindowS = 0.02;  // an impact's k: its peak over the first 20 ms
inline constexpr double kForceWindowS = 0.1;    // a push's estimate: the mean over the last 100 ms (and its baseline)
const char* estimator_name(int e);
// True when this build has the KDL column (orocos_kdl found at configure time).
bool kdl_available();

// A ball obstacle of radius R about c, a spring-damper along its outward normal n, pushing
// only: F = n max(0, k d + c_d d'), d = R - |x - c| the penetration. (A ball in front of the
// path rather than a plane: a curved path can start on the far side of a plane.)
struct Obstacle {
  double center[3] = {0, 0, 0};
  double radius = 0.05;    // m
  double stiffness = 5e4;  // N/m
  double damping = 200.0;  // N.s/m
};
void obstacle_force(const Obstacle& o, const double* x, const double* v, double* f);

// Percentile (0..100) of the values, linear interpolation between order statistics; NaN if empty.
double percentile(std::vector<double> v, double p);

struct StudyOptions {
  Arm arm = Arm::kPuma;
  int free_runs = 200;
  int contact_runs = 200;
  std::uint64_t seed = 1;
  int substeps = 10;
  double period_s = 1e-3;
  double model_error = 0.1;
  double payload_max = -1;      // kg; < 0: the arm's default (SCARA 0.204 (2 N), PUMA 2 kg)
  double encoder_bits = 20;     // joint encoder counts per turn = 2^bits (SCARA joint 3: 1 um)
  double noise_amplitude = 2e-6;  // rad (m)
  double threshold_scales[3] = {0.5, 1.0, 2.0};
  std::string design_dir;       // robots/ and specs/ of the design tool
  long grid_points = 0;         // 0: the spec's (a smaller grid for quick runs)
  long lmi_grid_points = 0;     // 0: the spec's; the detection design's starting LMI vertices
  int m_samples = 0;            // q samples of the box for the detection design and the momentum
                                // observer's noise part; 0: the contact spec's 4096 (>= 256)
  double y_compensation = 0;    // 0: the arm's default (SCARA 30, PUMA 23.2)
  bool kdl = true;               // run KDL's estimator where possible (PUMA, built with KDL)
  std::function<void(double)> progress;
};

struct EstimatorRun {
  double peak_ratio = 0;        // max over the run of the debounced |tau^_i| / th_i (ROC)
  int onsets[2] = {0, 0};       // contact-level onsets at scale 1; [1] collision level
  int alarms[3] = {0, 0, 0};    // runs with peak_ratio > threshold_scales[s] (0/1)
  // contact runs
  bool detected = false;        // contact-level onset within the window
  double latency_s = -1;
  int isolated_link = -1;
  int expected_link = -1;       // the most distal joint whose true |tau_ext,i| > th_i at the onset
  double latency_bound_s = 0;   // contact_latency_bound for k_excess (a step of k th at the first contact)
  double excess_peak_s = 0;     // when the true ratio reached k_excess, after the first contact
};

struct RunRecord {
  int index = 0;
  bool contact = false, impact = false;
  double payload_kg = 0, friction_scale = 0, model_error = 0;
  int link = -1;                 // contact link (joint index)
  double k_excess = 0;           // max_i |tau_ext,i| / th_i over the first kExcessWindowS (NLDO thresholds)
  double k_excess_mo = 0;        // the same against the momentum observer's thresholds
  double contact_time_s = -1;    // first sample with a nonzero contact force
  double peak_force_before = 0;  // N, until the NLDO's collision onset (the reaction)
  double peak_force_after = 0;   // N, after it
  double reaction_time_s = -1;
  double force_200ms_after = 0;  // N, 200 ms after the reaction (or the last sample before)
  double force_true = 0, force_error_rel = -1, sigma_min = 0;  // pushes: quasi-static estimate
  double force_error_rel_mo = -1;
  double force_error_rel_kdl = -1;
  int kdl_errors = 0;            // samples where KDL's estimator returned an error code
  double max_velocity_ratio = 0;
  bool stable = true;
  EstimatorRun est[kEstimators];
};

struct ThresholdsSummary {  // per estimator, as derived (contact level)
  std::vector<double> static_part, velocity_gain, model_gain, collision_static;
  double rate = 0, rho = 0, arming_time_s = 0, latency_bound_3x_s = 0, gain = 0;
};
// KDL's column uses the momentum observer's thresholds and gain: it is the same first-order
// observer (rate K per joint), discretised differently (docs/contact-study.md).

struct StudyResult {
  Arm arm = Arm::kPuma;
  int dof = 0;
  double y_compensation = 0, y_detection = 0;  // detection: Y = y_detection Mbar
  double detection_rate = 0, detection_rate_least = 0;  // certified (used; least found), 1/s
  double detection_spread = 0, detection_spread_scalar = 0, detection_coupling = 0;
  bool detection_q_bar_is_centre = false;
  std::vector<double> detection_q_bar, detection_y_matrix;  // q_bar; Y row-major
  int estimators = 2;    // 3 with the KDL column
  std::string kdl;       // "present", or why the KDL column is absent
  ThresholdsSummary thresholds[kEstimators];
  std::vector<double> disturbance_rate, payload_torque;  // what the thresholds were derived from
  std::vector<RunRecord> runs;
  std::string message;  // "" unless it failed
  bool ok = false;
};

Result<StudyResult> run_contact_study(const StudyOptions& o);

// ROC points of one estimator: (false-alarm rate over the free runs, detection rate over the
// contact runs) at each scale of the thresholds.
struct RocPoint { double scale, false_alarm_rate, detection_rate; };
std::vector<RocPoint> roc(const StudyResult& r, int estimator, const std::vector<double>& scales);

// ---------------------------------------------------------------------------------------------
struct CliOptions : study::CommonOptions {
  CliOptions() { out_dir = "out/contact"; }
  std::vector<Arm> arms{Arm::kScara, Arm::kPuma};
  StudyOptions study{};
};
std::string cli_usage();
Result<CliOptions> parse_cli(int argc, const char* const* argv);

// Writes DIR/<arm>_free.csv, <arm>_contact.csv, <arm>_roc.csv, summary.json and (plots)
// roc.png. Returns false with a message on stderr if a file cannot be written.
bool write_outputs(const CliOptions& c, const std::vector<StudyResult>& results);

}  // namespace nldo::sim::contact_study
