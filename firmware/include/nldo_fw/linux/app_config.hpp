// The Linux joint controller's configuration: one JSON file, read and validated completely
// BEFORE the control loop starts (the loop never parses, allocates or fails on configuration).
//
// File layout (units in the names; every field not marked optional is required; unknown fields
// are errors, so a misspelt key cannot silently fall back to a default):
//   {
//     "period_us": 1000,                       control period
//     "realtime": {"priority": 80,             SCHED_FIFO priority of the control thread, 1..99
//                  "lock_memory": true,        optional (true): mlockall(MCL_CURRENT|MCL_FUTURE)
//                  "cpu": -1},                 optional (-1): pin the control thread to a CPU
//     "run": {"duration_s": 0, "cycles": 0,    optional: 0 = until SIGINT/SIGTERM (the command
//                                              line's --duration / --cycles override)
//             "auto_enable": true,             optional: request enable after the first valid sample
//             "exit_on_fault": true},          optional: a fault ends the run (exit status 4)
//     "controller": {"kp": [..N], "kv": [..N],           1/s^2, 1/s
//                    "observer": {"y": 95.8 | [..N] | [..N*N]},   Y = y I, diag, or row-major
//                    "compensation": "shared_model" | "none",    optional (shared_model)
//                    "torque_limit_nm": [..N],                   optional (none)
//                    "q_min": [..N], "q_max": [..N], "qd_abs_max": [..N]},  optional (none)
//     "loop": {"timeout_us": 2500, "max_stale_cycles": 3,        optional (these defaults)
//              "enable_mask": 15, "require_homed": true},        optional (all joints, true)
//     "telemetry": {"path": "telemetry.csv"},  CSV file written by the telemetry thread
//     "contact": {...},                        optional: the collision detector (below)
//     "reference": {...},                      optional for sim, REQUIRED for can and omni (below)
//     "backend": {"sim": {...}}                exactly one key: the backend this binary is built
//   }                                          for (a can/omni binary rejects a sim section)
//
// Reference of a real arm ("reference"). It always starts at the FIRST MEASURED position q0
// (never at zero: a step to zero on a real arm is dangerous); time t counts from the cycle
// that first sees a valid sample, in whole control periods:
//   {"kind": "hold"}                                   q_ref = q0
//   {"kind": "move", "target": [..N], "duration_s": T} quintic point-to-point q0 -> target over
//                                                      T (rest to rest: zero velocity and
//                                                      acceleration at both ends), then held
//   {"kind": "sinusoid", "amplitude": [..N], "frequency_hz": [..N], "ramp_s": R}
//                                                      q0 + e(t) a sin(2 pi f t), e a quintic
//                                                      ramp 0 -> 1 over R s (optional, 0: none;
//                                                      without it qd_ref jumps to a w at t = 0)
// The sim binary without a "reference" section follows the section 5 pick-and-place (65).
//
// Collision detection ("contact", optional; docs/contact.md): the detector on tau_d^ supervises
// every cycle and each event goes into the summary.
//   {"contact_nm": [..N], "collision_nm": [..N],       static threshold parts, > 0, collision >=
//                                                      contact
//    "velocity_gain": [..N], "model_gain": [..N],      optional (0): N.m s/rad and the fraction of
//                                                      |tau|, the same for both levels
//    "debounce_samples": 3, "release_samples": 10, "release_ratio": 0.7,   optional
//    "reaction": "none" | "stop0" | "stop1" | "reflex_hold",              optional (none)
//    "stop_time_s": 0.2}                                                  optional, stop1
//
// Backend sections. sim: {"substeps": 10, "payload_n": 2.0, "friction": true,
// "trajectory_s": 10.0, "homed": true}, all optional: the SCARA of section 5 (Table 2 plant,
// RK4 with stick-slip friction) following the pick-and-place reference over trajectory_s.
// A can or omni section is not interpreted here: it is kept as text (backend_section_json) for
// the backend's own JSON parser, which names its fields the same way.
//
// Errors are values: the functions return a ConfigStatus whose message names the field
// ("controller.kp[2]: expected a number").
//
// Equation numbers are those of Mohammadi et al. (2013); the reference is in docs/observer.md.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nldo_fw/linux/cli_options.hpp"

namespace nldo::fw::linux_app {

struct SimSection {
  int substeps = 10;          // plant RK4 substeps per period (>= 10: a 10 kHz plant at 1 kHz)
  double payload_n = 2.0;     // weight at the end effector, N
  bool friction = true;       // Table 2 stick-slip friction
  double trajectory_s = 10.0; // T of the pick-and-place reference (65)
  bool homed = true;          // false: samples carry kJointNotHomed
};

enum class ReferenceKind : std::uint8_t { kNone, kHold, kMove, kSinusoid };

struct ReferenceSection {
  ReferenceKind kind = ReferenceKind::kNone;  // kNone: no "reference" section
  std::vector<double> target;                 // move: rad or m per joint
  double duration_s = 0.0;                    // move: T
  std::vector<double> amplitude;              // sinusoid: rad or m per joint
  std::vector<double> frequency_hz;           // sinusoid: per joint
  double ramp_s = 0.0;                        // sinusoid: amplitude fade-in
};

enum class ContactReaction : std::uint8_t { kNone, kStop0, kStop1, kReflexHold };

struct ContactSection {
  bool enabled = false;  // a "contact" section was given
  std::vector<double> contact_nm, collision_nm, velocity_gain, model_gain;
  int debounce_samples = 3;
  int release_samples = 10;
  double release_ratio = 0.7;
  ContactReaction reaction = ContactReaction::kNone;
  double stop_time_s = 0.2;
};

struct AppConfig {
  std::uint32_t period_us = 1000;
  int rt_priority = 80;
  bool lock_memory = true;
  int cpu = -1;
  double duration_s = 0.0;
  std::uint64_t cycles = 0;
  bool auto_enable = true;
  bool exit_on_fault = true;

  std::vector<double> kp, kv;            // 1/s^2, 1/s per joint
  std::vector<double> observer_y;        // 1, N or N*N values
  bool compensation = true;              // false: "none" (CTC alone)
  std::vector<double> torque_limit_nm;   // empty: no limit
  std::vector<double> q_min, q_max, qd_abs_max;  // empty: no bound

  std::uint64_t timeout_us = 2500;
  std::uint32_t max_stale_cycles = 3;
  std::uint32_t enable_mask = 0;  // 0: not given, all joints
  bool require_homed = true;

  std::string telemetry_path;
  ReferenceSection reference;
  ContactSection contact;
  std::string backend;  // the key of the "backend" object
  SimSection sim;       // parsed here when backend == "sim"
  // The backend section as JSON text, for a backend with its own parser (can: the CAN
  // master's machine description; omni: the calibration), called by that backend's main.
  std::string backend_section_json;
};

struct ConfigStatus {
  bool ok = true;
  std::string error;  // names the field when !ok
};

// Parses and validates a configuration text. `expected_backend` is the backend the binary was
// built for ("sim", "can", "omni"); a file for another backend is an error, and so is a can or
// omni file without a "reference" section.
ConfigStatus parse_app_config(const std::string& json_text, const std::string& expected_backend, AppConfig& out);

// Reads the file, then parse_app_config (errors are prefixed with the path).
ConfigStatus load_app_config(const std::string& path, const std::string& expected_backend, AppConfig& out);

// The per-joint arrays (controller and reference) against the robot's joint count (known only
// to the templated part); a move target must lie inside controller.q_min/q_max when given.
ConfigStatus check_joint_count(const AppConfig& config, int dof);

// The start of every main: the command line (an error: the usage, exit 1; --help: the usage
// and `backend_help`, exit 0), the configuration file for `backend`, and its per-joint arrays
// against `dof` (exit 2). Messages go to stderr prefixed with `program`. Returns -1 to go on,
// else the exit status for main.
int load_cli_and_config(int argc, const char* const* argv, const char* program, const char* backend, int dof,
                        const char* backend_help, CliOptions& cli, AppConfig& config);

}  // namespace nldo::fw::linux_app
