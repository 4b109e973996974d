// The PHANToM closed loop of the section 6 study through the Omni backend: ControlLoop +
// JointController (the study's NLDO configuration) -> OmniBackend -> the simulated Omni's
// packets -> the study's StickSlipPlant (friction, payload), and back through the DAC.
//
// What the device adds to the in-process study is its measurement and actuation: positions
// quantised to 15000 counts/rev (Delta = 4.19e-4 rad), velocity by a backward difference of
// those positions, torque quantised to the DAC count. Two comparisons:
//  1. Against an in-process loop (no HAL, no packets) that applies exactly that measurement
//     model: bit for bit the same torques and RMS. So the backend, the protocol and the
//     transport introduce nothing beyond the quantisation.
//  2. Against the study itself (run_phantom_study, exact q and qd): see the test.
#include <gtest/gtest.h>

#include "nldo_sim/phantom_study.hpp"

#include "nldo/nldo.hpp"

#include <cmath>
#include <cstring>
#include <vector>

#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/omni/omni_backend.hpp"
#include "nldo_sim/omni/simulated_omni.hpp"

namespace nldo::test {
namespace {

namespace po = hal::omni;
namespace ph = sim::phantom;
using V2 = Vec<double, 2>;
using sim::omni::SimOmniConfig;
using sim::omni::SimOmniFault;
using sim::omni::SimOmniTransport;

// The study's plant (StudyPlant of host_sim/src/phantom_study.cpp) behind the device's plant interface.
struct StudyPlant {
  static constexpr int kDof = 2;
  using Plant = sim::StickSlipPlant<model::Phantom<double>>;
  explicit StudyPlant(const ph::PhantomOptions& o)
      : model(model::phantom_table5_central()),
        plant(model, o.friction ? ph::omni_friction() : sim::FrictionModel<2>{}),
        m_g_l1((o.payload_sign_printed ? 1.0 : -1.0) * o.payload_mass_kg * ph::kGravity * model.parameters().l1),
        substeps(o.substeps) {}
  const Plant::State& state() const { return plant.state(); }
  V2 external(const V2& q) const { return V2(0.0, m_g_l1 * std::sin(q(1))); }
  void advance(const V2& tau, double period_s) {
    plant.advance(tau, period_s, substeps, [this](const V2& q) { return external(q); });
  }
  model::Phantom<double> model;
  Plant plant;
  double m_g_l1;
  int substeps;
};

using Controller = control::JointController<model::Phantom<double>>;

Controller::Config study_controller_config(const ph::PhantomOptions& o) {
  Controller::Config cfg;  // as sim::phantom::run_phantom_study_in for kNldo
  cfg.gains.kp = V2::Constant(o.kp);
  cfg.gains.kv = V2::Constant(o.kd);
  cfg.observer.period_s = o.period_s;
  cfg.compensation = control::Compensation::kSharedModel;
  cfg.observer.y = observer::scalar_gain<2>(o.y);
  return cfg;
}

// Table 6/7 accumulation with the study's definitions; u_applied is what the plant integrated.
struct Accumulator {
  const model::Phantom<double> ctl_model{};
  model::Phantom<double>::Data pd{}, cd{};
  model::DynamicsTerms<double, 2> pt{}, ct{};
  V2 sum_e = V2::Zero(), sum_d = V2::Zero();
  long n = 0;
  std::vector<double> torque;  // commanded, both joints, per sample
  std::vector<double> q_true;  // the plant's q, both joints, per sample
  void add(const StudyPlant& p, const V2& q, const V2& qd, const V2& ref_q, const V2& u_cmd, const V2& u_applied,
           const V2& tau_hat) {
    const V2 f = p.plant.interval_start_friction();
    model::compute_terms(p.model, pd, q, qd, pt);
    model::compute_terms(ctl_model, cd, q, qd, ct);
    const V2 qdd = pt.mass.diagonal().cwiseInverse().cwiseProduct(u_applied + f + p.external(q) - pt.nonlinear);
    const V2 tau_d = ct.mass * qdd + ct.nonlinear - u_cmd;
    sum_e += (ref_q - q).cwiseAbs2();
    sum_d += (tau_d - tau_hat).cwiseAbs2();
    ++n;
    torque.push_back(u_cmd(0));
    torque.push_back(u_cmd(1));
    q_true.push_back(q(0));
    q_true.push_back(q(1));
  }
  V2 rms_position() const { return (sum_e / static_cast<double>(n)).cwiseSqrt(); }
  V2 rms_disturbance() const { return (sum_d / static_cast<double>(n)).cwiseSqrt(); }
};

constexpr double kNmPerCount = 2.2e-4;  // the simulated device's DAC scale (0.45 N.m full scale)

struct OmniRun {
  Accumulator acc;
  fw::LoopState final_state = fw::LoopState::kBoot;
  fw::LoopError error = fw::LoopError::kNone;
  hal::HalCounters hal{};
  po::OmniCounters omni{};
  std::uint32_t running_cycles = 0;
};

using Transport = SimOmniTransport<StudyPlant>;
using Backend = po::OmniBackend<Transport, double, 2>;
using Loop = fw::ControlLoop<Backend, Controller>;

SimOmniConfig device_config() {
  SimOmniConfig d;
  for (int m = 0; m < 3; ++m) d.nm_per_count[m] = kNmPerCount;
  d.encoder_home_counts[2] = 32000;  // the run's q3 swing (+-0.5 rad = +-1194 counts) crosses the int16 wrap
  d.log_capacity = 16;               // the loop does not need the log
  return d;
}

po::OmniCalibration calibration(const SimOmniConfig& d) {
  po::OmniCalibration c;
  c.torque_calibrated = true;
  for (int m = 0; m < 3; ++m) c.motor[m] = {d.nm_per_count[m], d.sign[m]};
  return c;
}

OmniRun run_through_omni(const ph::PhantomOptions& o, int velocity_window, std::uint32_t first_packet_counter = 0) {
  OmniRun out;
  StudyPlant plant(o);
  SimOmniConfig d = device_config();
  d.first_packet_counter = first_packet_counter;
  Transport transport(plant, d);
  po::OmniBackendConfig bc;
  bc.period_s = o.period_s;
  bc.velocity_window = velocity_window;
  Backend backend(transport, bc, calibration(d));
  const model::Phantom<double> ctl_model;
  Controller ctl(ctl_model);
  Loop loop(backend, ctl);
  if (loop.configure(Loop::Config{}, study_controller_config(o)) != fw::LoopError::kNone) return out;
  loop.request_enable();
  const long n = std::lround(o.duration_s / o.period_s);
  V2 q_prev = V2::Zero(), qd_prev = V2::Zero(), ref_prev = V2::Zero(), u_prev = V2::Zero(), app_prev = V2::Zero(),
     hat_prev = V2::Zero();
  out.acc.torque.reserve(static_cast<std::size_t>(2 * n + 2));
  for (long k = 0; k <= n + 1; ++k) {
    const control::Reference<double, 2> ref = o.reference.at(static_cast<double>(k) * o.period_s);
    const auto r = loop.cycle(ref);
    // The read of cycle k advanced the plant over interval k - 1: account that sample now.
    if (k >= 1) out.acc.add(plant, q_prev, qd_prev, ref_prev, u_prev, app_prev, hat_prev);
    if (r.state != fw::LoopState::kRunning) break;
    q_prev = plant.state().q;
    qd_prev = plant.state().qd;
    ref_prev = ref.q;
    u_prev = r.torque;
    app_prev = transport.held_torque();
    hat_prev = r.tau_hat;
  }
  out.final_state = loop.state();
  out.error = loop.last_error();
  out.hal = backend.counters();
  out.omni = backend.omni_counters();
  out.running_cycles = loop.counters().running_cycles;
  return out;
}

// The same loop in process, with the device's measurement model written out independently.
Accumulator run_quantised_in_process(const ph::PhantomOptions& o) {
  Accumulator acc;
  StudyPlant plant(o);
  const model::Phantom<double> ctl_model;
  Controller ctl(ctl_model);
  EXPECT_EQ(ctl.configure(study_controller_config(o)), observer::ConfigError::kNone);
  const double rad_per_count = nldo::kTwoPi / 15000.0;
  const long n = std::lround(o.duration_s / o.period_s);
  acc.torque.reserve(static_cast<std::size_t>(2 * n + 2));
  V2 q_meas_prev = V2::Zero();
  for (long k = 0; k <= n; ++k) {
    const control::Reference<double, 2> ref = o.reference.at(static_cast<double>(k) * o.period_s);
    const V2 q = plant.state().q, qd = plant.state().qd;
    V2 q_meas, qd_meas = V2::Zero();
    for (int i = 0; i < 2; ++i) q_meas(i) = static_cast<double>(std::llround(q(i) / rad_per_count)) * rad_per_count;
    if (k > 0) qd_meas = (q_meas - q_meas_prev) / (1.0 * o.period_s);
    q_meas_prev = q_meas;
    const auto out = ctl.step(q_meas, qd_meas, ref);
    V2 applied;
    for (int i = 0; i < 2; ++i) applied(i) = static_cast<double>(std::lround(out.torque_command(i) / kNmPerCount)) * kNmPerCount;
    plant.advance(applied, o.period_s);
    acc.add(plant, q, qd, ref.q, out.torque_command, applied, out.tau_hat);
  }
  return acc;
}

ph::PhantomOptions study_options(double duration_s) {
  ph::PhantomOptions o;
  o.study_case = ph::PhantomCase::kNldo;
  o.scalar = ph::ScalarKind::kDouble;
  o.duration_s = duration_s;
  o.keep_log = false;
  return o;
}

// The device's packet counter is a free-running 32-bit count (49.7 days at 1 kHz). The backend
// takes modular differences of it, so a run whose counter crosses 2^32 (it starts 300 packets
// before) is the same run, bit for bit, with no packet counted lost and no fault.
TEST(OmniClosedLoop, PacketCounterWrapChangesNothing) {
  const ph::PhantomOptions o = study_options(0.6);
  const OmniRun from_zero = run_through_omni(o, 1);
  const OmniRun across_wrap = run_through_omni(o, 1, UINT32_MAX - 299u);
  ASSERT_EQ(from_zero.final_state, fw::LoopState::kRunning);
  ASSERT_EQ(across_wrap.final_state, fw::LoopState::kRunning) << fw::to_string(across_wrap.error);
  EXPECT_GT(across_wrap.omni.packets, 300u);  // the wrap was crossed
  EXPECT_EQ(across_wrap.omni.lost_packets, 0u);
  EXPECT_EQ(across_wrap.hal.faults, 0u);
  EXPECT_EQ(across_wrap.running_cycles, from_zero.running_cycles);
  ASSERT_EQ(across_wrap.acc.torque.size(), from_zero.acc.torque.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < from_zero.acc.torque.size(); ++i)
    if (std::memcmp(&across_wrap.acc.torque[i], &from_zero.acc.torque[i], sizeof(double)) != 0) ++differing;
  EXPECT_EQ(differing, 0u);
}

// One 20 s run of the study's NLDO case (Y = 0.02 I) through the device, velocity_window = 1.
// Run time: three 20 s closed loops (omni, in-process quantised, the study), ~8 s under ASan.
TEST(OmniClosedLoop, MatchesTheQuantisedInProcessLoopBitForBitAndTheStudyWithinQuantisation) {
  ph::PhantomOptions o = study_options(20.0);
  const OmniRun omni = run_through_omni(o, 1);
  ASSERT_EQ(omni.final_state, fw::LoopState::kRunning) << fw::to_string(omni.error);
  EXPECT_EQ(omni.running_cycles, 20002u);  // samples 0..20000 plus the one that closes the last interval
  EXPECT_EQ(omni.hal.read_errors, 0u);
  EXPECT_EQ(omni.omni.lost_packets, 0u);
  EXPECT_EQ(omni.omni.dac_saturations, 0u);

  // 1. Bit for bit the in-process loop with the device's measurement model.
  const Accumulator ref = run_quantised_in_process(o);
  ASSERT_EQ(omni.acc.torque.size(), ref.torque.size());
  std::size_t first_diff = ref.torque.size();
  for (std::size_t i = 0; i < ref.torque.size() && first_diff == ref.torque.size(); ++i)
    if (omni.acc.torque[i] != ref.torque[i]) first_diff = i;
  EXPECT_EQ(first_diff, ref.torque.size()) << "torque sequences differ from sample " << first_diff / 2;
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(omni.acc.rms_position()(i), ref.rms_position()(i));
    EXPECT_EQ(omni.acc.rms_disturbance()(i), ref.rms_disturbance()(i));
  }

  // 2. Against the study (exact q, qd, torque). The device's errors, from its resolution:
  //    q: uniform in +-Delta/2, RMS Delta/sqrt(12) = 1.21e-4 rad (Delta = 2 pi / 15000);
  //    qd = backward difference: RMS sqrt(2) Delta / (sqrt(12) dt) = 0.171 rad/s (dt = 1 ms);
  //    torque: uniform in +-c/2 per DAC count c = 2.2e-4 N.m, RMS c / sqrt(12) = 6.4e-5 N.m.
  //    Through the CTC they are an acceleration error w with RMS at most
  //    sigma_w = Kp sigma_q + Kd sigma_qd + sigma_u / M^ii (summed: no independence assumed), a
  //    white sequence at fs = 1 kHz. The error dynamics e'' + Kd e' + Kp e = w have
  //    int |G(j w)|^2 dw / 2 pi = 1 / (2 Kd Kp), so RMS(q_omni - q_study) ~ sigma_w / sqrt(2 Kd Kp fs).
  //    Tracking RMS then differs by at most that (triangle inequality). The observer (slow:
  //    L = Y M^-1 <= 10.4 /s) and the dissipative friction are left out of this estimate.
  //  Disturbance: tau_d^ = z + Y qd, so the velocity error enters tau_d^ directly with RMS
  //    y sigma_qd = 3.4e-3 N.m: RMS(tau_d - tau_d^) grows by at most that (triangle inequality).
  const ph::PhantomResult study = ph::run_phantom_study([&] {
    ph::PhantomOptions with_log = o;
    with_log.keep_log = true;
    return with_log;
  }());
  ASSERT_TRUE(study.stable) << study.message;
  ASSERT_EQ(study.log.size() * 2, omni.acc.q_true.size());
  const double delta = nldo::kTwoPi / 15000.0, dt = o.period_s;
  const double sigma_q = delta / std::sqrt(12.0), sigma_qd = std::sqrt(2.0) * sigma_q / dt;
  const double sigma_u = kNmPerCount / std::sqrt(12.0);
  const V2 m_hat = ph::nominal_diagonal_inertia();  // M^ii at q3 = 0 (M11 varies by +-15 % over the run)
  V2 diff = V2::Zero();
  for (std::size_t k = 0; k < study.log.size(); ++k)
    for (int i = 0; i < 2; ++i) diff(i) += std::pow(omni.acc.q_true[2 * k + static_cast<std::size_t>(i)] - study.log[k].q[i], 2);
  diff = (diff / static_cast<double>(study.log.size())).cwiseSqrt();
  for (int i = 0; i < 2; ++i) {
    const double sigma_w = o.kp * sigma_q + o.kd * sigma_qd + sigma_u / m_hat(i);
    const double bound = sigma_w / std::sqrt(2.0 * o.kd * o.kp / dt);
    std::printf("joint %d: RMS position omni %.5e study %.5e; RMS(q_omni - q_study) %.3e (estimate %.3e); "
                "RMS disturbance omni %.4e study %.4e (bound %.4e)\n",
                i, omni.acc.rms_position()(i), study.rms_position(i), diff(i), bound, omni.acc.rms_disturbance()(i),
                study.rms_disturbance(i), study.rms_disturbance(i) + o.y * sigma_qd);
    EXPECT_LE(diff(i), bound) << i;
    EXPECT_LE(std::fabs(omni.acc.rms_position()(i) - study.rms_position(i)), bound) << i;
    EXPECT_LE(omni.acc.rms_disturbance()(i), study.rms_disturbance(i) + o.y * sigma_qd) << i;
    EXPECT_GT(omni.acc.rms_disturbance()(i), study.rms_disturbance(i)) << i;  // the noise is there
  }
}

// A bus reset in the middle of the closed loop: the loop faults with kBusError, the safe packet
// is the first thing the device receives after the reset notification, and nothing moves the
// arm any more. Run time: 1.5 s simulated.
TEST(OmniClosedLoop, BusResetInTheLoopEndsWithZeroTorqueFirst) {
  const ph::PhantomOptions o = study_options(1.5);
  StudyPlant plant(o);
  SimOmniConfig d = device_config();
  d.log_capacity = 8192;
  Transport transport(plant, d);
  transport.inject({SimOmniFault::kBusReset, 1000, 1});
  Backend backend(transport, po::OmniBackendConfig{}, calibration(d));
  const model::Phantom<double> ctl_model;
  Controller ctl(ctl_model);
  Loop loop(backend, ctl);
  ASSERT_EQ(loop.configure(Loop::Config{}, study_controller_config(o)), fw::LoopError::kNone);
  loop.request_enable();
  std::size_t log_before_fault = 0;
  long fault_cycle = -1;
  for (long k = 0; k < 1500; ++k) {
    const std::size_t before = transport.log_entries().size();
    const auto r = loop.cycle(o.reference.at(static_cast<double>(k) * o.period_s));
    if (r.state == fw::LoopState::kFault && fault_cycle < 0) {
      fault_cycle = k;
      log_before_fault = before;
    }
  }
  ASSERT_EQ(fault_cycle, 1001);  // period 1000 has no packet (held), 1001 takes the notification
  EXPECT_EQ(loop.last_error(), fw::LoopError::kBusError);
  EXPECT_EQ(backend.fault(), po::OmniFault::kBusReset);
  const auto& log = transport.log_entries();
  ASSERT_LT(log_before_fault, log.size());
  po::TxPacket first;
  ASSERT_EQ(log[log_before_fault].kind, sim::omni::SimOmniLogEntry::kTransmit);
  ASSERT_TRUE(po::decode_tx(log[log_before_fault].bytes, 16, first));
  EXPECT_FALSE(first.motors_on());
  for (int m = 0; m < 3; ++m) EXPECT_EQ(first.dac[m], po::kDacZero);
  EXPECT_TRUE(transport.held_torque().isZero());
  EXPECT_EQ(loop.counters().fault_count(fw::LoopError::kBusError), 1u);
}

// The loop's lifecycle over the Omni: out of the inkwell the arm is not homed, so an enable
// request faults (kNotHomed) with the motors never switched on; docked, homing happens in the
// read and the same request runs. Run time: a few cycles.
TEST(OmniClosedLoop, EnableNeedsHomingInTheInkwell) {
  const ph::PhantomOptions o = study_options(0.1);
  StudyPlant plant(o);
  SimOmniConfig d = device_config();
  d.docked_packets = 0;  // the stylus is out of the inkwell from the start
  Transport transport(plant, d);
  Backend backend(transport, po::OmniBackendConfig{}, calibration(d));
  const model::Phantom<double> ctl_model;
  Controller ctl(ctl_model);
  Loop loop(backend, ctl);
  ASSERT_EQ(loop.configure(Loop::Config{}, study_controller_config(o)), fw::LoopError::kNone);
  const auto ref = o.reference.at(0.0);
  EXPECT_EQ(loop.cycle(ref).state, fw::LoopState::kWaitingForEnable);  // watched with the motors off
  loop.request_enable();
  const auto r = loop.cycle(ref);
  EXPECT_EQ(r.state, fw::LoopState::kFault);
  EXPECT_EQ(loop.last_error(), fw::LoopError::kNotHomed);
  EXPECT_FALSE(backend.enabled());
  EXPECT_FALSE(transport.last_tx().motors_on());
  EXPECT_TRUE(transport.held_torque().isZero());
  // Dock, reset, enable: homed in the first docked read, running in the same cycle.
  transport.set_docked(true);
  ASSERT_EQ(loop.reset_fault(), fw::LoopError::kNone);
  loop.request_enable();
  EXPECT_EQ(loop.cycle(ref).state, fw::LoopState::kRunning);
  EXPECT_TRUE(backend.homed());
  transport.set_docked(false);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(loop.cycle(ref).state, fw::LoopState::kRunning);
  EXPECT_TRUE(transport.last_tx().motors_on());
}

}  // namespace
}  // namespace nldo::test
