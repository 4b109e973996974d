// The fault matrix (issue 14): every fault the host can inject, into every backend it has, with
// the real fw::ControlLoop in a closed loop:
//   - SimBackend over the SCARA plant (its SimFault injections);
//   - CanBackend (the CiA 402 master) over the in-process DriveEmulator and the SCARA plant
//     (drive faults, EMCY, TPDO silence, heartbeat loss, garbage frames, error frames, transmit
//     failures on the master's endpoint);
//   - OmniBackend over the simulated PHANToM Omni and the section 6 plant (SimOmniFault);
//   - the Cortex-M images' ReplayBackend (firmware/cortex_m/replay_backend.hpp, the same source
//     the host twin of the images builds) in the SCARA Q16.16 and float images' configuration,
//     on a recording of the pick-and-place reference: the faults a replay can have (the
//     recording ends; a sample outside the Q16.16 step's range). Its samples are Q16.16
//     integers, so a non-finite sample cannot occur;
//   - on each backend, the loop-level faults: a NaN or Inf in the reference (the controller's
//     own check, kControllerFault; not for Q16.16, whose reference cannot hold one).
// For each row the test measures, from the injection (cycle 1 = the first cycle after it): the
// cycle in which the loop latched the fault, the cycle in which the actuator side is at zero
// torque (the backend's applied torque; CAN: every drive's target and actual torque 0 and the
// master's controlword quick stop; Omni: the held DAC torque 0 and the motors-off bit), the
// counters that moved, and whether reset_fault() + request_enable() runs again once the cause
// is gone. It asserts the properties for every row:
//   - zero torque at the actuator within 3 cycles of the fault being observable (the latch
//     cycle: faults whose detection is a configured window -- K stale samples, the sample
//     timeout, the heartbeat timeout -- are observable when the window ends, and that window
//     is asserted as the bound of "latched in cycle", derived from the configuration);
//   - the loop's fault counter for the code is 1 and at least one named counter moved;
//     a tolerated transient (a held cycle) is counted too;
//   - recovery as the backends document: reset_fault() is refused while a cause persists
//     (asserted where the row says so), and succeeds once it is gone.
// The matrix is written as Markdown to $NLDO_FAULT_MATRIX_OUT (default: fault-matrix.md in the
// build folder); docs/fault-matrix.md is that file, committed. Simulated time: the run takes
// about 1.5 s under the sanitizers, so it is a unit test.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "nldo/nldo.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/can_error_frame.hpp"
#include "nldo_hal/can/loopback_bus.hpp"
#include "nldo_hal/omni/omni_backend.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_sim/can/drive_emulator.hpp"
#include "nldo_sim/can/master_config_bridge.hpp"
#include "nldo_sim/can/pumped_transport.hpp"
#include "nldo_sim/omni/simulated_omni.hpp"
#include "nldo_sim/phantom_study.hpp"
#include "nldo_sim/scara_study.hpp"
#include "replay_backend.hpp"
#include "scara_can_rig.hpp"

namespace nldo::test {
namespace {

using fw::LoopError;
using fw::LoopState;
using V4 = Vec<double, 4>;
using V2 = Vec<double, 2>;
using Counters = std::map<std::string, std::uint64_t>;

constexpr std::uint64_t kPeriodUs = 1000;  // every rig runs at 1 kHz

// ---- counters, by name --------------------------------------------------------------------------
// Only counters that record something unusual: the per-cycle traffic (reads, writes, frames,
// packets, heartbeats, cycles) moves every cycle and names nothing.
void add_loop(Counters& c, const fw::LoopCounters& l) {
  c["loop.stale_samples"] = l.stale_samples;
  c["loop.missing_samples"] = l.missing_samples;
  c["loop.held_cycles"] = l.held_cycles;
  c["loop.faults"] = l.faults;
  c["loop.fault_reset_failures"] = l.fault_reset_failures;
  for (int i = 1; i < static_cast<int>(code_count<LoopError>()); ++i)
    c[std::string("loop.faults_by_code[") + fw::to_string(static_cast<LoopError>(i)) + "]"] =
        l.faults_by_code[i];
}
void add_hal(Counters& c, const hal::HalCounters& h) {
  c["hal.read_errors"] = h.read_errors;
  c["hal.write_errors"] = h.write_errors;
  c["hal.stale_samples"] = h.stale_samples;
  c["hal.lost_samples"] = h.lost_samples;
  c["hal.malformed"] = h.malformed;
  c["hal.faults"] = h.faults;
  c["hal.bus_errors"] = h.bus_errors;
}
void add_controller(Counters& c, const control::ControllerCounters& k) {
  c["ctl.faulted_steps"] = k.faulted_steps;
}
void add_can(Counters& c, const hal::can::CanCounters& k) {
  c["can.missed_tpdo_cycles"] = k.missed_tpdo_cycles;
  c["can.emcy"] = k.emcy;
  c["can.emcy_resets"] = k.emcy_resets;
  c["can.unknown_ids"] = k.unknown_ids;
  c["can.wrong_length"] = k.wrong_length;
  c["can.unexpected_frames"] = k.unexpected_frames;
  c["can.error_frames"] = k.error_frames;
  c["can.error_passive"] = k.error_passive;
  c["can.bus_off"] = k.bus_off;
  c["can.tx_failures"] = k.tx_failures;
  c["can.tx_no_buffers"] = k.tx_no_buffers;
  c["can.torque_saturations"] = k.torque_saturations;
  c["can.torque_limited"] = k.torque_limited;
  for (int i = 1; i < static_cast<int>(code_count<hal::can::CanFault>()); ++i)
    c[std::string("can.faults_by_code[") + hal::can::to_string(static_cast<hal::can::CanFault>(i)) +
      "]"] = k.faults_by_code[i];
}
void add_omni(Counters& c, const hal::omni::OmniCounters& o) {
  c["omni.lost_packets"] = o.lost_packets;
  c["omni.repeated_packets"] = o.repeated_packets;
  c["omni.dac_saturations"] = o.dac_saturations;
  c["omni.transmit_errors"] = o.transmit_errors;
  c["omni.restarts"] = o.restarts;
  for (int i = 1; i < static_cast<int>(code_count<hal::omni::OmniFault>()); ++i)
    c[std::string("omni.faults_by_kind[") +
      hal::omni::to_string(static_cast<hal::omni::OmniFault>(i)) + "]"] = o.faults_by_kind[i];
}

Counters delta(const Counters& before, const Counters& after) {
  Counters d;
  for (const auto& [name, v] : after) {
    const auto it = before.find(name);
    const std::uint64_t b = it == before.end() ? 0 : it->second;
    if (v != b) d[name] = v - b;
  }
  return d;
}

// ---- the loop-level reference faults ------------------------------------------------------------
enum class RefPoison { kNone, kNanQ, kInfQdd };

template <class Ref>
void poison(Ref& r, RefPoison p) {
  if (p == RefPoison::kNanQ) r.q(0) = std::numeric_limits<double>::quiet_NaN();
  if (p == RefPoison::kInfQdd) r.qdd(r.qdd.size() - 1) = std::numeric_limits<double>::infinity();
}

// ---- the SimBackend rig (as tests/firmware/test_control_loop.cpp's) -----------------------------
template <class S>
typename control::JointController<model::Scara<S>>::Config scara_study_config(
    const sim::StudyOptions& o) {
  typename control::JointController<model::Scara<S>>::Config cfg;
  cfg.gains.kp = V4::Constant(2.0).template cast<S>();
  cfg.gains.kv = V4::Constant(1.5).template cast<S>();
  cfg.torque_limit = sim::detail::limit_to<S>(o.torque_limit);
  cfg.observer.y = observer::scalar_gain<4>(o.y);
  cfg.observer.period_s = o.period_s;
  cfg.compensation = control::Compensation::kSharedModel;
  return cfg;
}

struct SimRig {
  static constexpr const char* kName = "simulation (SimBackend)";
  using Backend = hal::SimBackend<sim::ScaraPlant>;
  using Ctl = control::JointController<model::Scara<double>>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16>;

  SimRig()
      : plant(model, sim::scara_friction_table2(), 2.0, 10),
        backend(plant),
        ctl(model),
        loop(backend, ctl) {
    options.duration_s = 2.0;
  }
  bool start() {
    return loop.configure(loop_config, scara_study_config<double>(options)) == LoopError::kNone &&
           loop.request_enable() == LoopError::kNone;
  }
  Loop::Result cycle() {
    const double t = static_cast<double>(k++) * options.period_s;
    auto ref = sim::pick_and_place<4>(sim::scara_pick_and_place_target(), options.duration_s, t);
    if (poison_cycles > 0) {
      --poison_cycles;
      poison(ref, poison_kind);
    }
    const auto r = loop.cycle(ref);
    Loop::Record rec;
    while (loop.telemetry().pop(rec)) {}
    return r;
  }
  bool actuator_zero() const { return backend.applied_torque().isZero(0.0); }
  std::string reaction() const {
    return backend.enabled() ? "zero torque, enabled" : "zero torque, disabled";
  }
  bool reaction_ok() const { return !backend.enabled(); }
  Loop& lp() { return loop; }
  Counters counters() const {
    Counters c;
    add_loop(c, loop.counters());
    add_hal(c, backend.counters());
    add_controller(c, ctl.counters());
    return c;
  }
  // The sample index of the next cycle's read (injections are scheduled by it).
  std::uint64_t next_sample() const { return backend.sample_index() + 1; }

  model::Scara<double> model;
  sim::ScaraPlant plant;
  Backend backend;
  Ctl ctl;
  Loop loop;
  Loop::Config loop_config{};
  sim::StudyOptions options{};
  std::uint32_t k = 0;
  RefPoison poison_kind = RefPoison::kNone;
  int poison_cycles = 0;
};

// ---- the CAN rig: CanBackend -> LoopbackBus -> DriveEmulator -> SCARA plant -----------------------
// As tests/can_emulator/test_can_closed_loop.cpp's (the SCARA machine on one CAN FD bus).
namespace cr = can_rig;
using CanBus = hal::can::LoopbackBus<1024, 4>;
using CanEndpoint = CanBus::Endpoint;
using Emu = sim::can::DriveEmulator<4, CanEndpoint>;
using CanPump = sim::can::EmulatorPump<Emu, cr::Coupling>;
using CanTransport = sim::can::PumpedTransport<CanEndpoint, CanPump>;
using CanMaster = hal::can::CanBackend<4, double, CanTransport, sim::can::SimClock>;

struct CanRig {
  static constexpr const char* kName = "CAN master + drive emulator";
  using Loop = fw::ControlLoop<CanMaster, cr::Ctl, 16>;
  static constexpr double kY = 40.0;

  bool start() {
    if (!bus->attach(master_ep) || !bus->attach(drive_ep)) return false;
    Emu::Config ec;
    if (!sim::can::emulator_config_from(machine, ec)) return false;
    CanEndpoint* drive_buses[] = {&drive_ep};
    if (!emu->configure(ec, drive_buses, 1).ok()) return false;
    coupling.publish(*emu);
    emu->power_on();
    transport = std::make_unique<CanTransport>(master_ep, CanPump{&time, emu.get(), &coupling});
    CanTransport* transports[] = {transport.get()};
    backend = std::make_unique<CanMaster>(machine, transports, 1, sim::can::SimClock{&time});
    loop = std::make_unique<Loop>(*backend, ctl);
    if (loop->configure({}, cr::nldo_config(kY)) != LoopError::kNone) return false;
    emu->poll(time.now_us, coupling);  // the drives answer configure()'s first SYNC
    return loop->request_enable() == LoopError::kNone;
  }
  Loop::Result cycle() {
    auto ref = cr::reference_at(static_cast<double>(k++) * cr::kPeriodS);
    if (poison_cycles > 0) {
      --poison_cycles;
      poison(ref, poison_kind);
    }
    const auto r = loop->cycle(ref);
    emu->poll(time.now_us, coupling);  // the drives act on this write's RPDOs and SYNC
    time.now_us += kPeriodUs;
    Loop::Record rec;
    while (loop->telemetry().pop(rec)) {}
    return r;
  }
  Loop& lp() { return *loop; }
  // Zero torque commanded and applied on every drive (a drive out of operation enabled applies
  // none, whatever its last target).
  bool actuator_zero() const {
    for (int d = 0; d < 4; ++d) {
      if (emu->target_torque_permille(d) != 0 &&
          emu->drive_state(d) == hal::can::cia402::DriveState::kOperationEnabled)
        return false;
      if (emu->torque_actual_permille(d) != 0) return false;
    }
    return true;
  }
  // The controlword the master sends every drive: quick stop while a backend fault is latched
  // (CanBackend::disable()); after a loop-level fault (nothing latched in the master) quick stop
  // with the default quick stop option code 0, shutdown with a ramped one.
  std::string reaction() const {
    const std::uint16_t cw = backend->controlword(0);
    for (int d = 1; d < 4; ++d)
      if (backend->controlword(d) != cw) return "controlwords differ";
    if (cw == hal::can::cia402::kCwQuickStop)
      return "quick stop (controlword 0x0002) to every drive";
    if (cw == hal::can::cia402::kCwShutdown) return "shutdown (controlword 0x0006) to every drive";
    return "controlword " + std::to_string(cw);
  }
  bool reaction_ok() const {
    for (int d = 0; d < 4; ++d) {
      const std::uint16_t cw = backend->controlword(d);
      if (backend->fault() != hal::can::CanFault::kNone
              ? cw != hal::can::cia402::kCwQuickStop
              : (cw != hal::can::cia402::kCwQuickStop && cw != hal::can::cia402::kCwShutdown))
        return false;
    }
    return true;
  }
  Counters counters() const {
    Counters c;
    add_loop(c, loop->counters());
    add_hal(c, backend->counters());
    add_can(c, backend->can_counters());
    add_controller(c, ctl.counters());
    return c;
  }

  hal::can::CanMasterConfig machine = cr::scara_fd_machine();
  const model::Scara<double> plant_model;
  cr::Plant plant{plant_model, sim::scara_friction_table2(), 2.0, 10};
  cr::Coupling coupling{plant, cr::kPeriodS, sim::can::PlantClock::kSync};
  sim::can::SimTime time;
  std::unique_ptr<CanBus> bus = std::make_unique<CanBus>();
  CanEndpoint master_ep, drive_ep;
  std::unique_ptr<Emu> emu = std::make_unique<Emu>();
  std::unique_ptr<CanTransport> transport;
  std::unique_ptr<CanMaster> backend;
  const model::Scara<double> ctl_model;
  cr::Ctl ctl{ctl_model};
  std::unique_ptr<Loop> loop;
  std::uint32_t k = 0;
  RefPoison poison_kind = RefPoison::kNone;
  int poison_cycles = 0;
};

// ---- the Omni rig: OmniBackend -> simulated Omni -> section 6 plant (as tests/omni's) -----------
namespace ph = sim::phantom;
struct OmniPlant {
  static constexpr int kDof = 2;
  using Plant = sim::StickSlipPlant<model::Phantom<double>>;
  explicit OmniPlant(const ph::PhantomOptions& o)
      : model(model::phantom_table5_central()),
        plant(model, o.friction ? ph::omni_friction() : sim::FrictionModel<2>{}),
        m_g_l1((o.payload_sign_printed ? 1.0 : -1.0) * o.payload_mass_kg * ph::kGravity *
               model.parameters().l1),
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

struct OmniRig {
  static constexpr const char* kName = "Omni + simulated device";
  using Transport = sim::omni::SimOmniTransport<OmniPlant>;
  using Backend = hal::omni::OmniBackend<Transport, double, 2>;
  using Ctl = control::JointController<model::Phantom<double>>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16>;

  static ph::PhantomOptions options() {
    ph::PhantomOptions o;
    o.study_case = ph::PhantomCase::kNldo;
    o.scalar = ph::ScalarKind::kDouble;
    o.keep_log = false;
    return o;
  }
  static sim::omni::SimOmniConfig device() {
    sim::omni::SimOmniConfig d;
    d.log_capacity = 16;
    return d;
  }
  static hal::omni::OmniCalibration calibration(const sim::omni::SimOmniConfig& d) {
    hal::omni::OmniCalibration c;
    c.torque_calibrated = true;
    for (int m = 0; m < 3; ++m) c.motor[m] = {d.nm_per_count[m], d.sign[m]};
    return c;
  }

  OmniRig()
      : o(options()),
        plant(o),
        transport(plant, device()),
        backend(transport, hal::omni::OmniBackendConfig{}, calibration(device())),
        ctl(ctl_model),
        loop(backend, ctl) {}
  bool start() {
    Ctl::Config cfg;  // the section 6 study's NLDO controller
    cfg.gains.kp = V2::Constant(o.kp);
    cfg.gains.kv = V2::Constant(o.kd);
    cfg.observer.period_s = o.period_s;
    cfg.compensation = control::Compensation::kSharedModel;
    cfg.observer.y = observer::scalar_gain<2>(o.y);
    return loop.configure(Loop::Config{}, cfg) == LoopError::kNone &&
           loop.request_enable() == LoopError::kNone;
  }
  Loop::Result cycle() {
    auto ref = o.reference.at(static_cast<double>(k++) * o.period_s);
    if (poison_cycles > 0) {
      --poison_cycles;
      poison(ref, poison_kind);
    }
    const auto r = loop.cycle(ref);
    Loop::Record rec;
    while (loop.telemetry().pop(rec)) {}
    return r;
  }
  // The device's held motor torque is zero and it is not listening to a motors-on packet (after
  // a bus reset it streams nothing until the restart).
  bool actuator_zero() const {
    return transport.held_torque().isZero(0.0) &&
           (!transport.streaming() || !transport.last_tx().motors_on());
  }
  std::string reaction() const {
    return transport.streaming() ? "safe packet (DAC zero, motors off)"
                                 : "safe packet; device not streaming";
  }
  bool reaction_ok() const { return !backend.enabled(); }
  Loop& lp() { return loop; }
  Counters counters() const {
    Counters c;
    add_loop(c, loop.counters());
    add_hal(c, backend.counters());
    add_omni(c, backend.omni_counters());
    c["traffic.omni.packets"] = backend.omni_counters().packets;
    add_controller(c, ctl.counters());
    return c;
  }
  // The device period of the next cycle's packet.
  std::uint64_t next_period() const { return transport.period() + 1; }
  bool inject(sim::omni::SimOmniFault kind, std::uint32_t count, std::uint32_t length = 20) {
    sim::omni::SimOmniInjection j;
    j.kind = kind;
    j.first_period = next_period();
    j.count = count;
    j.length = length;
    return transport.inject(j);
  }

  ph::PhantomOptions o;
  OmniPlant plant;
  Transport transport;
  Backend backend;
  const model::Phantom<double> ctl_model;
  Ctl ctl;
  Loop loop;
  std::uint32_t k = 0;
  RefPoison poison_kind = RefPoison::kNone;
  int poison_cycles = 0;
};


// ---- the Cortex-M replay: ReplayBackend on a recording, the SCARA images' controller ----------
// The recording is the pick-and-place reference (q, qd) in Q16.16 raw, as the images' recording
// is; the controller is the images' (firmware/cortex_m/app.cpp: Kp = 2, Kv = 1.5, Y = 95.8,
// 100 N.m, no input bounds). A recording is long enough for every row (warm-up, fault, recovery).
template <class S>
struct ReplayRig {
  static constexpr const char* kName = fixed::is_q_v<S> ? "Cortex-M replay, SCARA Q16.16 (host build)"
                                                        : "Cortex-M replay, SCARA float (host build)";
  using Backend = fw::ReplayBackend<S, 4>;
  using Ctl = control::JointController<model::Scara<S>>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16>;
  static constexpr int kSamples = 600;

  explicit ReplayRig(int samples = kSamples)
      : q_raw(new std::int32_t[kSamples][4]),
        qd_raw(new std::int32_t[kSamples][4]),
        backend(q_raw.get(), qd_raw.get(), samples, static_cast<std::uint32_t>(kPeriodUs)),
        ctl(model),
        loop(backend, ctl) {
    for (int i = 0; i < kSamples; ++i) {
      const auto r = reference(i);
      for (int j = 0; j < 4; ++j) {
        q_raw[i][j] = static_cast<std::int32_t>(std::lround(r.q(j) * 65536.0));
        qd_raw[i][j] = static_cast<std::int32_t>(std::lround(r.qd(j) * 65536.0));
      }
    }
  }
  static control::Reference<double, 4> reference(int k) {
    return sim::pick_and_place<4>(sim::scara_pick_and_place_target(), 2.0,
                                  static_cast<double>(k) * 1e-3);
  }
  bool start() {
    typename Ctl::Config cfg;
    cfg.gains.kp = Vec<S, 4>::Constant(S(2));
    cfg.gains.kv = Vec<S, 4>::Constant(S(1.5));
    cfg.observer.y = observer::scalar_gain<4>(95.8);
    cfg.torque_limit = Vec<S, 4>::Constant(S(100));
    cfg.observer.period_s = 1e-3;
    return loop.configure(typename Loop::Config{}, cfg) == LoopError::kNone &&
           loop.request_enable() == LoopError::kNone;
  }
  typename Loop::Result cycle() {
    auto ref = reference(static_cast<int>(k++));
    if (poison_cycles > 0) {
      --poison_cycles;
      poison(ref, poison_kind);
    }
    control::Reference<S, 4> r;
    for (int j = 0; j < 4; ++j) {
      r.q(j) = S(ref.q(j));
      r.qd(j) = S(ref.qd(j));
      r.qdd(j) = S(ref.qdd(j));
    }
    const auto out = loop.cycle(r);
    typename Loop::Record rec;
    while (loop.telemetry().pop(rec)) {}
    return out;
  }
  // The replay's output (what the image hands to its output stage): zero unless enabled.
  bool actuator_zero() const { return backend.applied_torque().isZero(S(0)); }
  std::string reaction() const { return "zero torque (the replay's output)"; }
  bool reaction_ok() const { return actuator_zero(); }
  Loop& lp() { return loop; }
  Counters counters() const {
    Counters c;
    add_loop(c, loop.counters());
    add_hal(c, backend.counters());
    add_controller(c, ctl.counters());
    c["ctl.saturated_steps"] = ctl.counters().saturated_steps;
    return c;
  }
  // The sample the next cycle reads (one read per cycle from the first).
  int next_sample() const { return static_cast<int>(k); }

  std::unique_ptr<std::int32_t[][4]> q_raw, qd_raw;
  model::Scara<S> model;
  Backend backend;
  Ctl ctl;
  Loop loop;
  std::uint32_t k = 0;
  RefPoison poison_kind = RefPoison::kNone;
  int poison_cycles = 0;
};
using ReplayQ16Rig = ReplayRig<fixed::Q<16>>;
using ReplayFloatRig = ReplayRig<float>;

// ---- one row --------------------------------------------------------------------------------------
template <class R>
struct Spec {
  std::string fault;                    // what is injected, in words
  std::function<bool(R&)> inject;       // before the next cycle; false = refused (a test bug)
  LoopError expect = LoopError::kNone;  // kNone: a tolerated transient (held cycles), not a fault
  int latch_bound = 1;                  // latest cycle the fault may latch in (1 = the first)
  std::string bound_reason = "observable at once";
  std::vector<std::string> must_count;  // counters that must have moved
  int window = 20;                      // cycles observed after the injection (tolerated rows)
  // Recovery. persists: reset_fault() right after the fault must be refused (kFaultResetFailed).
  bool persists = false;
  std::function<void(R&)> clear;  // removes the cause (nullptr: gone by itself)
  std::string clear_text;
  // A step the backend documents before it runs again (the Omni: re-homing in the inkwell after
  // a fault that may have broken encoder continuity). The test first shows that without it the
  // enable is refused, then takes it.
  std::function<void(R&)> prerequisite;
  std::string prerequisite_text;
  // Further checks on the counters' deltas over the cycles observed (traffic counters included).
  std::function<void(const Counters& delta, int cycles)> check;
  // The rig (nullptr: default-constructed), for a fault that is a property of the rig itself.
  std::function<std::unique_ptr<R>()> make;
  // A known gap (what is wrong, and where): the row is run as a tolerated one (held cycles,
  // counted, no fault within the window), so that a fix of the gap fails the row here and the
  // row is then moved to the fault it should be.
  std::string gap;
  // A cause that cannot go away (non-empty: the row's recovery text): reset_fault() is refused
  // (persists must be set) and no recovery is attempted.
  std::string no_recovery;
};

struct Row {
  std::string backend, fault, error, latched, zero, reaction, counters, recovery, bound;
};

// The counters that moved; traffic counters (they move every cycle) only where a row names them.
std::string join(const Counters& d, const std::vector<std::string>& named) {
  std::string s;
  for (const auto& [name, v] : d) {
    const bool is_named = std::find(named.begin(), named.end(), name) != named.end();
    if (name.rfind("traffic.", 0) == 0 && !is_named) continue;
    if (!s.empty()) s += ", ";
    s += name + " +" + std::to_string(v);
  }
  return s.empty() ? "none" : s;
}

constexpr int kWarmUp = 200;    // cycles running before the injection (torque flowing)
constexpr int kAfterLatch = 3;  // cycles watched at zero torque after the latch
constexpr int kRecoveryCycles = 20;

template <class R>
Row run_row(const Spec<R>& spec) {
  SCOPED_TRACE(std::string(R::kName) + ": " + spec.fault);
  Row row;
  row.backend = R::kName;
  row.fault = spec.fault;
  auto rig = spec.make ? spec.make() : std::make_unique<R>();
  if (!rig->start()) {
    ADD_FAILURE() << "the rig does not start";
    return row;
  }
  bool torque_flowed = false;
  for (int n = 0; n < kWarmUp; ++n) {
    const auto r = rig->cycle();
    if (r.state != LoopState::kRunning) {
      ADD_FAILURE() << "warm-up cycle " << n << ": " << fw::to_string(r.state) << " "
                    << fw::to_string(r.error);
      return row;
    }
    if (!rig->actuator_zero()) torque_flowed = true;
  }
  EXPECT_TRUE(torque_flowed);  // teeth: zero torque afterwards is the fault reaction, not idleness
  const Counters c0 = rig->counters();
  if (!spec.inject(*rig)) {
    ADD_FAILURE() << "injection refused";
    return row;
  }

  int latched = 0, zero = 0, observed = 0;
  LoopError error = LoopError::kNone;
  const int limit =
      spec.expect == LoopError::kNone ? spec.window : spec.latch_bound + kAfterLatch + 1;
  for (int n = 1; n <= limit; ++n) {
    const auto r = rig->cycle();
    observed = n;
    if (latched == 0 && r.state == LoopState::kFault) {
      latched = n;
      error = r.error;
    }
    if (latched != 0) {
      if (zero == 0 && rig->actuator_zero()) {
        zero = n;
        row.reaction = rig->reaction();
        EXPECT_TRUE(rig->reaction_ok()) << row.reaction;
      }
      if (zero != 0) {
        EXPECT_TRUE(rig->actuator_zero()) << "cycle " << n << ": torque after zero";
      }
      if (n >= latched + kAfterLatch && zero != 0) break;
    } else if (spec.expect == LoopError::kNone) {
      EXPECT_EQ(r.state, LoopState::kRunning) << "cycle " << n;
    }
  }
  const Counters c1 = rig->counters();
  const Counters d = delta(c0, c1);
  row.counters = join(d, spec.must_count);
  for (const std::string& name : spec.must_count)
    EXPECT_GT(d.count(name), 0u) << name << " did not move: " << row.counters;
  if (spec.check) spec.check(d, observed);

  if (spec.expect == LoopError::kNone) {
    EXPECT_EQ(latched, 0) << "faulted with " << fw::to_string(error);
    EXPECT_NE(row.counters, "none") << "a tolerated transient must be counted";
    row.error = "none (tolerated)";
    row.latched = "-";
    row.zero = "-";
    row.reaction = "-";
    row.recovery = d.count("loop.held_cycles") != 0 ? "not a fault: the torque is held " +
                                                          std::to_string(d.at("loop.held_cycles")) +
                                                          " cycle(s), the loop keeps running"
                                                    : "not a fault: the loop keeps running";
    row.bound = spec.bound_reason;
    if (!spec.gap.empty()) {
      row.error = "none: **gap**";
      row.recovery = "**gap**: " + spec.gap;
    }
    return row;
  }

  EXPECT_EQ(error, spec.expect) << fw::to_string(error);
  if (latched == 0) {
    ADD_FAILURE() << "no fault within " << limit << " cycles";
    return row;
  }
  EXPECT_LE(latched, spec.latch_bound) << spec.bound_reason;
  if (zero == 0) {
    ADD_FAILURE() << "no zero torque";
    return row;
  }
  EXPECT_LE(zero - latched + 1, 3) << "zero torque must follow within 3 cycles of the latch";
  EXPECT_EQ(d.count(std::string("loop.faults_by_code[") + fw::to_string(spec.expect) + "]"), 1u);
  EXPECT_EQ(rig->lp().counters().fault_count(spec.expect),
            c0.at(std::string("loop.faults_by_code[") + fw::to_string(spec.expect) + "]") + 1);
  row.error = std::string("`") + fw::to_string(error) + "`";
  row.latched = std::to_string(latched);
  row.zero = std::to_string(zero);
  row.bound = spec.bound_reason;

  // Recovery.
  std::string rec;
  if (spec.persists) {
    EXPECT_EQ(rig->lp().reset_fault(), LoopError::kFaultResetFailed) << "the cause persists";
    EXPECT_EQ(rig->lp().state(), LoopState::kFault);
    rig->cycle();
    EXPECT_TRUE(rig->actuator_zero());
    rec = "refused while the cause persists (`" +
          std::string(fw::to_string(LoopError::kFaultResetFailed)) + "`); ";
  }
  if (!spec.no_recovery.empty()) {
    EXPECT_TRUE(spec.persists) << "a cause that cannot go away persists";
    row.recovery = rec + spec.no_recovery;
    return row;
  }
  if (spec.clear) spec.clear(*rig);
  rig->cycle();  // one cycle with the cause gone
  if (spec.prerequisite) {
    const LoopError first_reset = rig->lp().reset_fault();
    EXPECT_EQ(first_reset, LoopError::kNone) << fw::to_string(first_reset);
    EXPECT_EQ(rig->lp().request_enable(), LoopError::kNone);
    const auto refused = rig->cycle();
    EXPECT_EQ(refused.state, LoopState::kFault);
    EXPECT_EQ(refused.error, LoopError::kNotHomed) << fw::to_string(refused.error);
    EXPECT_TRUE(rig->actuator_zero());
    rec += "without " + spec.prerequisite_text + " the enable is refused (`" +
           fw::to_string(refused.error) + "`); ";
    spec.prerequisite(*rig);
    rig->cycle();
  }
  const LoopError reset = rig->lp().reset_fault();
  EXPECT_EQ(reset, LoopError::kNone) << fw::to_string(reset);
  EXPECT_EQ(rig->lp().request_enable(), LoopError::kNone);
  int running = 0;
  bool torque_again = false;
  for (int n = 1; n <= kRecoveryCycles; ++n) {
    const auto r = rig->cycle();
    if (running == 0 && r.state == LoopState::kRunning) running = n;
    if (running != 0) {
      EXPECT_EQ(r.state, LoopState::kRunning)
          << "recovery cycle " << n << ": " << fw::to_string(r.error);
    } else if (n == kRecoveryCycles) {
      ADD_FAILURE() << "last recovery cycle: " << fw::to_string(r.state) << " "
                    << fw::to_string(r.error);
    }
    if (running != 0 && !rig->actuator_zero()) torque_again = true;
  }
  EXPECT_NE(running, 0) << "not running again";
  EXPECT_TRUE(torque_again);
  const bool recovered = reset == LoopError::kNone && running != 0 && torque_again;
  rec += recovered ? "recovers" : "DOES NOT RECOVER";
  if (!spec.clear_text.empty()) rec += " " + spec.clear_text;
  if (spec.prerequisite)
    rec += std::string(spec.clear_text.empty() ? " after " : " and ") + spec.prerequisite_text;
  if (recovered)
    rec += " (running " + std::to_string(running) + " cycle" + (running == 1 ? "" : "s") +
           " after the enable request)";
  row.recovery = rec;
  return row;
}

// The loop-level rows, the same on every rig: a NaN or Inf in the reference.
template <class R>
void add_reference_rows(std::vector<Spec<R>>& specs) {
  Spec<R> nan;
  nan.fault = "NaN in the reference q (1 cycle)";
  nan.inject = [](R& r) {
    r.poison_kind = RefPoison::kNanQ;
    r.poison_cycles = 1;
    return true;
  };
  nan.expect = LoopError::kControllerFault;
  nan.must_count = {"ctl.faulted_steps"};
  specs.push_back(nan);
  Spec<R> inf = nan;
  inf.fault = "+Inf in the reference qdd (1 cycle)";
  inf.inject = [](R& r) {
    r.poison_kind = RefPoison::kInfQdd;
    r.poison_cycles = 1;
    return true;
  };
  specs.push_back(inf);
}

std::vector<Spec<SimRig>> sim_specs() {
  using F = hal::SimFault;
  const fw::ControlLoop<SimRig::Backend, SimRig::Ctl, 16>::Config lc{};
  const int k_stale = static_cast<int>(lc.max_stale_cycles);
  // The n-th missing sample faults when n x period > timeout.
  const int n_timeout = static_cast<int>(lc.timeout_us / kPeriodUs) + 1;
  auto sim_inject = [](F kind, std::uint32_t count, int joint = 0) {
    return [=](SimRig& r) { return r.backend.inject({kind, r.next_sample(), count, joint}); };
  };
  std::vector<Spec<SimRig>> s;
  {
    Spec<SimRig> x;
    x.fault = "NaN in q (joint 2, 1 sample)";
    x.inject = sim_inject(F::kNanSample, 1, 2);
    x.expect = LoopError::kNonFiniteSample;
    x.must_count = {"loop.faults_by_code[non-finite sample]"};
    s.push_back(x);
  }
  {
    Spec<SimRig> x;
    x.fault = "stale sample x " + std::to_string(k_stale - 1) + " (K - 1)";
    x.inject = sim_inject(F::kStaleSample, static_cast<std::uint32_t>(k_stale - 1));
    x.must_count = {"loop.stale_samples", "loop.held_cycles", "hal.stale_samples"};
    x.bound_reason = "K = " + std::to_string(k_stale) + " stale samples fault";
    s.push_back(x);
    x.fault = "stale sample x " + std::to_string(k_stale) + " (K)";
    x.inject = sim_inject(F::kStaleSample, static_cast<std::uint32_t>(k_stale));
    x.expect = LoopError::kStaleSample;
    x.latch_bound = k_stale;
    x.must_count = {"loop.stale_samples", "hal.stale_samples"};
    s.push_back(x);
  }
  {
    Spec<SimRig> x;
    x.fault = "missing sample x " + std::to_string(n_timeout - 1);
    x.inject = sim_inject(F::kMissingSample, static_cast<std::uint32_t>(n_timeout - 1));
    x.must_count = {"loop.missing_samples", "loop.held_cycles", "hal.lost_samples"};
    x.bound_reason = "timeout " + std::to_string(lc.timeout_us) + " us";
    s.push_back(x);
    x.fault = "missing sample x 10";
    x.inject = sim_inject(F::kMissingSample, 10);
    x.expect = LoopError::kSensorTimeout;
    x.latch_bound = n_timeout;
    x.bound_reason = "timeout " + std::to_string(lc.timeout_us) + " us: the " +
                     std::to_string(n_timeout) + "rd missing sample";
    x.must_count = {"loop.missing_samples", "hal.lost_samples"};
    x.clear = [](SimRig& r) {  // run until the injection window has passed
      for (int i = 0; i < 10; ++i) r.cycle();
    };
    x.clear_text = "after the samples return";
    s.push_back(x);
  }
  {
    Spec<SimRig> x;
    x.fault = "device fault (joint 1, 1 sample; latches)";
    x.inject = sim_inject(F::kDeviceFault, 1, 1);
    x.expect = LoopError::kDeviceFault;
    x.must_count = {"hal.faults", "hal.read_errors"};
    s.push_back(x);
    x.fault = "device fault (joint 1, cause persists 50 samples)";
    x.inject = sim_inject(F::kDeviceFault, 50, 1);
    x.persists = true;
    x.clear = [](SimRig& r) {
      for (int i = 0; i < 50; ++i) r.cycle();
    };
    x.clear_text = "after the cause is gone";
    s.push_back(x);
  }
  {
    Spec<SimRig> x;
    x.fault = "bus error (1 sample)";
    x.inject = sim_inject(F::kBusError, 1);
    x.expect = LoopError::kBusError;
    x.must_count = {"hal.bus_errors", "hal.read_errors"};
    s.push_back(x);
  }
  add_reference_rows(s);
  return s;
}

std::vector<Spec<CanRig>> can_specs() {
  const hal::can::CanTimingConfig t = cr::scara_fd_machine().timing;
  const fw::ControlLoop<CanMaster, cr::Ctl, 16>::Config lc{};
  const int n_timeout = static_cast<int>(lc.timeout_us / kPeriodUs) + 1;
  std::vector<Spec<CanRig>> s;
  {
    Spec<CanRig> x;
    x.fault = "drive fault + EMCY (drive 1, reset accepted)";
    x.inject = [](CanRig& r) {
      r.emu->fault(1, 0x2310, 0);
      return true;
    };
    x.expect = LoopError::kDeviceFault;
    x.latch_bound = 2;  // the EMCY goes out at the drive's next poll, after this cycle's read
    x.bound_reason = "EMCY read in the cycle after the drive sent it";
    x.must_count = {"can.emcy", "can.faults_by_code[EMCY from drive]", "hal.faults"};
    s.push_back(x);
    x.fault = "drive fault + EMCY (drive 1, cause persists 400 SYNCs)";
    x.inject = [](CanRig& r) {
      r.emu->fault(1, 0x2310, 400);
      return true;
    };
    x.persists = true;
    x.clear = [](CanRig& r) {
      for (int i = 0; i < 400; ++i) r.cycle();
    };
    x.clear_text = "after the cause is gone";
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "EMCY warning, drive stays enabled (drive 2)";
    x.inject = [](CanRig& r) {
      r.emu->emcy(2, 0x4210);
      return true;
    };
    x.expect = LoopError::kDeviceFault;
    x.latch_bound = 2;
    x.bound_reason = "EMCY read in the cycle after the drive sent it";
    x.must_count = {"can.emcy", "can.faults_by_code[EMCY from drive]"};
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "TPDO silence, 1 SYNC (drive 3)";
    x.inject = [](CanRig& r) {
      r.emu->silence(3, 1);
      return true;
    };
    x.must_count = {"can.missed_tpdo_cycles", "loop.stale_samples", "loop.held_cycles"};
    x.bound_reason = "max_missed_cycles = " + std::to_string(t.max_missed_cycles);
    s.push_back(x);
    x.fault = "TPDO silence, until cleared (drive 3)";
    x.inject = [](CanRig& r) {
      r.emu->silence(3, sim::can::kForever);
      return true;
    };
    x.expect =
        LoopError::kDeviceFault;  // the master's TPDO timeout, before the loop's K stale samples
    x.latch_bound = static_cast<int>(t.max_missed_cycles) + 1;
    x.bound_reason = "max_missed_cycles = " + std::to_string(t.max_missed_cycles) +
                     ", +1: the TPDOs of the SYNC before the silence";
    x.must_count = {"can.missed_tpdo_cycles", "can.faults_by_code[drive stopped sending TPDOs]",
                    "hal.faults"};
    x.persists = true;
    x.clear = [](CanRig& r) { r.emu->silence(3, 0); };
    x.clear_text = "after the drive sends again";
    s.push_back(x);
    x.fault = "TPDO silence, every drive, until cleared";
    x.inject = [](CanRig& r) {
      for (int d = 0; d < 4; ++d) r.emu->silence(d, sim::can::kForever);
      return true;
    };
    x.expect =
        LoopError::kDeviceFault;  // the master's TPDO timeout; the loop's sample timeout is as long
    x.latch_bound = static_cast<int>(std::min<std::uint32_t>(
                        t.max_missed_cycles, static_cast<std::uint32_t>(n_timeout))) +
                    1;
    x.bound_reason = "max_missed_cycles = " + std::to_string(t.max_missed_cycles) +
                     ", +1: the TPDOs of the SYNC before the silence";
    x.must_count = {"can.missed_tpdo_cycles", "loop.missing_samples", "hal.lost_samples",
                    "can.faults_by_code[drive stopped sending TPDOs]"};
    x.clear = [](CanRig& r) {
      for (int d = 0; d < 4; ++d) r.emu->silence(d, 0);
    };
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "heartbeat stops for 600 ms (drive 2)";
    x.inject = [](CanRig& r) {
      r.emu->stop_heartbeat(2, 600);
      return true;
    };
    x.expect = LoopError::kDeviceFault;
    // The last beat came at most one producer period before the stop.
    x.latch_bound = static_cast<int>(t.heartbeat_timeout_us / kPeriodUs) + 2;
    x.bound_reason = "heartbeat timeout " + std::to_string(t.heartbeat_timeout_us / 1000) +
                     " ms after the last beat";
    x.must_count = {"can.faults_by_code[heartbeat lost]", "hal.faults"};
    x.persists = true;
    x.clear = [](CanRig& r) {
      for (int i = 0; i < 400; ++i) r.cycle();
    };
    x.clear_text = "after the heartbeats return";
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "TPDOs of 1 SYNC late by 1.5 periods (drive 1)";
    x.inject = [](CanRig& r) {
      r.emu->late(1, 1, 1500);
      return true;
    };
    x.must_count = {"loop.stale_samples"};
    x.bound_reason = "max_missed_cycles = " + std::to_string(t.max_missed_cycles);
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "garbage: a short TPDO and an unknown id (drive 0)";
    x.inject = [](CanRig& r) {
      r.emu->garbage(0);
      return true;
    };
    x.must_count = {"can.wrong_length", "can.unknown_ids"};
    x.bound_reason = "ignored, counted";
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "bus-off error frame";
    x.inject = [](CanRig& r) {
      return r.master_ep.inject_received(
          hal::can::error_frame::make(hal::can::error_frame::kBusOff));
    };
    x.expect = LoopError::kBusError;
    x.must_count = {"can.bus_off", "can.faults_by_code[bus-off]", "hal.bus_errors"};
    s.push_back(x);
    x.fault = "error-passive error frame (policy: fault)";
    x.inject = [](CanRig& r) {
      return r.master_ep.inject_received(hal::can::error_frame::make(
          hal::can::error_frame::kController, hal::can::error_frame::kCtrlTxPassive));
    };
    x.must_count = {"can.error_passive", "can.faults_by_code[controller error passive]"};
    s.push_back(x);
  }
  {
    Spec<CanRig> x;
    x.fault = "transmit fails (ENOBUFS) in 1 cycle";
    x.inject = [](CanRig& r) {
      r.master_ep.fail_next_sends(1, hal::can::CanIoStatus::kNoBuffers);
      return true;
    };
    x.must_count = {"can.tx_failures", "can.tx_no_buffers"};
    x.bound_reason = "max_tx_failure_cycles = " + std::to_string(t.max_tx_failure_cycles);
    s.push_back(x);
    x.fault = "transmit fails (ENOBUFS) in " + std::to_string(t.max_tx_failure_cycles) + " cycles";
    const int n = static_cast<int>(t.max_tx_failure_cycles);
    x.inject = [n](CanRig& r) {
      r.master_ep.fail_next_sends(n, hal::can::CanIoStatus::kNoBuffers);
      return true;
    };
    x.expect = LoopError::kWriteFailed;
    x.latch_bound = n;
    x.bound_reason =
        "max_tx_failure_cycles = " + std::to_string(t.max_tx_failure_cycles) + " consecutive";
    x.must_count = {"can.tx_failures", "can.faults_by_code[frames could not be sent]",
                    "hal.write_errors"};
    s.push_back(x);
  }
  add_reference_rows(s);
  return s;
}

std::vector<Spec<OmniRig>> omni_specs() {
  using F = sim::omni::SimOmniFault;
  const fw::ControlLoop<OmniRig::Backend, OmniRig::Ctl, 16>::Config lc{};
  const int k_stale = static_cast<int>(lc.max_stale_cycles);
  const int n_timeout = static_cast<int>(lc.timeout_us / kPeriodUs) + 1;
  auto dock = [](OmniRig& r) { r.transport.set_docked(true); };  // re-homing in the inkwell
  std::vector<Spec<OmniRig>> s;
  {
    Spec<OmniRig> x;
    x.fault = "packet dropped x 1";
    x.inject = [](OmniRig& r) { return r.inject(F::kDrop, 1); };
    x.must_count = {"omni.lost_packets", "loop.missing_samples", "loop.held_cycles"};
    x.bound_reason = "timeout " + std::to_string(lc.timeout_us) + " us";
    s.push_back(x);
    x.fault = "packet dropped x 10";
    x.inject = [](OmniRig& r) { return r.inject(F::kDrop, 10); };
    x.expect = LoopError::kSensorTimeout;
    x.latch_bound = n_timeout;
    x.bound_reason = "timeout " + std::to_string(lc.timeout_us) + " us: the " +
                     std::to_string(n_timeout) + "rd missing packet";
    x.must_count = {"loop.missing_samples", "hal.lost_samples"};
    x.clear = [](OmniRig& r) {
      for (int i = 0; i < 10; ++i) r.cycle();
    };
    x.clear_text = "after the packets return";
    // The first packet after the gap is a counter jump (> max_lost_packets), latched in kFault.
    x.prerequisite = dock;
    x.prerequisite_text = "re-homing in the inkwell";
    s.push_back(x);
  }
  {
    Spec<OmniRig> x;
    x.fault = "bad length (20 bytes)";
    x.inject = [](OmniRig& r) { return r.inject(F::kBadLength, 1, 20); };
    x.expect = LoopError::kMalformedSample;
    x.must_count = {"omni.faults_by_kind[malformed packet (length)]", "hal.malformed"};
    s.push_back(x);
  }
  {
    Spec<OmniRig> x;
    x.fault = "repeated packet x " + std::to_string(k_stale - 1) + " (K - 1)";
    x.inject = [k_stale](OmniRig& r) {
      return r.inject(F::kRepeat, static_cast<std::uint32_t>(k_stale - 1));
    };
    x.must_count = {"omni.repeated_packets", "loop.stale_samples", "loop.held_cycles"};
    x.bound_reason = "K = " + std::to_string(k_stale) + " stale samples fault";
    s.push_back(x);
    x.fault = "repeated packet x 10";
    x.inject = [](OmniRig& r) { return r.inject(F::kRepeat, 10); };
    x.expect = LoopError::kStaleSample;
    x.latch_bound = k_stale;
    x.must_count = {"omni.repeated_packets", "loop.stale_samples"};
    x.clear = [](OmniRig& r) {
      for (int i = 0; i < 10; ++i) r.cycle();
    };
    x.clear_text = "after the device moves on";
    s.push_back(x);
  }
  {
    Spec<OmniRig> x;
    x.fault = "bus reset";
    x.inject = [](OmniRig& r) { return r.inject(F::kBusReset, 1); };
    x.expect = LoopError::kBusError;
    x.latch_bound = 2;
    x.bound_reason = "its period has no packet (held), the next read takes the notification";
    x.must_count = {"omni.faults_by_kind[bus reset]"};
    x.prerequisite = dock;
    x.prerequisite_text = "re-homing in the inkwell";
    s.push_back(x);
    x.fault = "bus reset, Omni unplugged until cleared";
    x.inject = [](OmniRig& r) {
      r.transport.set_available(false);
      return r.inject(F::kBusReset, 1);
    };
    x.persists = true;
    x.clear = [](OmniRig& r) { r.transport.set_available(true); };
    x.clear_text = "after it is plugged in again";
    s.push_back(x);
  }
  {
    Spec<OmniRig> x;
    x.fault = "encoder glitch (motor 0, +5000 counts)";
    x.inject = [](OmniRig& r) {
      sim::omni::SimOmniInjection j;
      j.kind = F::kEncoderGlitch;
      j.first_period = r.next_period();
      j.count = 1;
      j.motor = 0;
      j.counts = 5000;
      return r.transport.inject(j);
    };
    x.expect = LoopError::kMalformedSample;
    x.must_count = {"omni.faults_by_kind[implausible encoder step]"};
    x.prerequisite = dock;
    x.prerequisite_text = "re-homing in the inkwell";
    s.push_back(x);
  }
  {
    Spec<OmniRig> x;
    x.fault = "transmit fails (1 period)";
    x.inject = [](OmniRig& r) { return r.inject(F::kTransmitFail, 1); };
    x.expect = LoopError::kWriteFailed;
    // The backend latches kTransportError in that write() (its safe packet cannot go out in
    // that period either: zero torque with the next period's packet).
    x.must_count = {"hal.write_errors", "omni.transmit_errors",
                    "omni.faults_by_kind[transport error]"};
    x.prerequisite = dock;  // its reset re-runs the start sequence
    x.prerequisite_text = "re-homing in the inkwell";
    s.push_back(x);
  }
  {
    Spec<OmniRig> x;
    x.fault = "extra packet in one period";
    x.inject = [](OmniRig& r) { return r.inject(F::kExtraPacket, 1); };
    x.bound_reason = "drained, the newest used";
    x.must_count = {"traffic.omni.packets"};
    x.check = [](const Counters& d, int cycles) {
      EXPECT_EQ(d.count("traffic.omni.packets") ? d.at("traffic.omni.packets") : 0u,
                static_cast<std::uint64_t>(cycles) + 1u)
          << "every packet accepted, the extra one too";
    };
    s.push_back(x);
  }
  add_reference_rows(s);
  return s;
}

template <class R>
std::vector<Spec<R>> replay_specs() {
  const typename R::Loop::Config lc{};
  const int n_timeout = static_cast<int>(lc.timeout_us / kPeriodUs) + 1;
  std::vector<Spec<R>> s;
  {
    Spec<R> x;
    x.fault = "end of the recording (no sample after the " + std::to_string(kWarmUp) + " warm-up cycles)";
    x.make = [] { return std::make_unique<R>(kWarmUp); };
    x.inject = [](R&) { return true; };
    // After the last sample the backend's clock runs on without a sample: the loop faults on
    // the sample age. The cause cannot go away (configure() replays the recording from the
    // start), so reset_fault() stays refused.
    x.expect = LoopError::kSensorTimeout;
    x.latch_bound = n_timeout;
    x.bound_reason = "timeout " + std::to_string(lc.timeout_us) + " us: the " +
                     std::to_string(n_timeout) + "rd missing sample";
    x.must_count = {"loop.missing_samples", "hal.lost_samples"};
    x.persists = true;
    x.no_recovery = "none by reset_fault(): the recording has ended; configure() replays it from "
                    "the start";
    s.push_back(x);
  }
  if constexpr (fixed::is_q_v<typename R::Backend::Scalar>) {
    Spec<R> x;
    x.fault = "sample out of the step's range (joint 1 q̇ = raw INT32_MAX, 32768 rad/s, 1 sample)";
    x.inject = [](R& r) {
      r.qd_raw[r.next_sample()][0] = INT32_MAX;
      return true;
    };
    x.expect = LoopError::kControllerFault;
    x.must_count = {"ctl.faulted_steps", "ctl.saturated_steps"};
    s.push_back(x);
  } else {
    add_reference_rows(s);
  }
  return s;
}

template <class R>
void run_all(const std::vector<Spec<R>>& specs, std::vector<Row>& rows) {
  for (const Spec<R>& spec : specs) rows.push_back(run_row(spec));
}

std::string output_path() {
  const char* env = std::getenv("NLDO_FAULT_MATRIX_OUT");
  if (env != nullptr && env[0] != '\0') return env;
  return NLDO_FAULT_MATRIX_DEFAULT_OUT;
}

std::string markdown(const std::vector<Row>& rows) {
  std::ostringstream md;
  md << "# Fault matrix\n\n"
        "Every fault the host can inject, into every backend it has (the Cortex-M replay on "
        "its host build),\nwith the firmware's "
        "`ControlLoop` and\n"
        "the SCARA or PHANToM controller of the studies in a closed loop at 1 kHz (simulated "
        "time). This page\n"
        "is generated by the test "
        "`FaultMatrix.EveryFaultOnEveryBackendReachesZeroTorqueCountedAndRecovers`\n"
        "(`tests/firmware/test_fault_matrix.cpp`, executable `nldo_fault_matrix_tests`, label "
        "`unit`), which\n"
        "also asserts, for every row, what issue 14 asks: zero torque within 3 cycles of the fault "
        "being\n"
        "observable, a counter that names it, and recovery by `reset_fault()` + `request_enable()` "
        "once the\n"
        "cause is gone (refused while it persists, where the row says so). To regenerate it:\n\n"
        "```sh\n"
        "cmake --build build/host-debug -j2 --target nldo_fault_matrix_tests\n"
        "NLDO_FAULT_MATRIX_OUT=docs/fault-matrix.md "
        "build/host-debug/tests/firmware/nldo_fault_matrix_tests\n"
        "```\n\n"
        "Without `NLDO_FAULT_MATRIX_OUT` the test writes `fault-matrix.md` in its build folder.\n\n"
        "Columns. *latched in cycle*: the cycle, counted from the injection (1 = the first cycle "
        "after it),\n"
        "in which the loop entered `kFault`. *zero torque in cycle*: the first cycle after which "
        "the\n"
        "actuator side is at zero torque: SimBackend's applied torque; on CAN every drive's target "
        "and\n"
        "actual torque (a drive out of operation enabled applies none) with the master's "
        "controlword\n"
        "shown (quick stop while a fault is latched in the master, as asserted); on the Omni the "
        "device's\n"
        "held motor torque and its motors-off bit. *bound on the latch*: when the fault becomes "
        "observable,\n"
        "from the configuration (a fault whose detection is a window -- K stale samples, the "
        "sample\n"
        "timeout, the CAN heartbeat timeout -- is observable when the window ends); the test "
        "asserts the\n"
        "latch no later. *counters that moved*: every counter of the loop (`loop.`), the "
        "backend's\n"
        "`HalCounters` (`hal.`), `CanCounters` (`can.`), `OmniCounters` (`omni.`) and the "
        "controller\n"
        "(`ctl.`) that changed from the injection to the end of the observation (per-cycle traffic "
        "such\n"
        "as reads, frames and packets is left out unless the row is about it). A row whose loop "
        "error is\n"
        "*none* is a tolerated transient: the loop holds the last torque or ignores the frame, "
        "keeps\n"
        "running, and the test asserts it is counted. A row marked **gap** is a known defect, "
        "run as it\n"
        "behaves today (and asserted so, so that its fix shows here) until it is fixed.\n\n"
        "The Cortex-M rows run the images' `ReplayBackend` (`firmware/cortex_m/replay_backend.hpp`)"
        " on the\n"
        "host, with the SCARA images' controller, on a 600-sample recording of the pick-and-place "
        "reference\n"
        "in Q16.16: its faults are those of a recording (it ends; a sample beyond the Q16.16 "
        "step's range).\n"
        "A non-finite sample cannot occur (the samples are integers). The images configure no "
        "`InputBounds`,\n"
        "so in float a finite sample beyond the range is not rejected as such; in Q16.16 the "
        "step's\n"
        "saturation makes it a fault (the row).\n\n";
  md << "| backend | fault injected | loop error | latched in cycle | zero torque in cycle | bound "
        "on the latch | "
        "zero-torque command | counters that moved | reset_fault() + request_enable() |\n";
  md << "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const Row& r : rows)
    md << "| " << r.backend << " | " << r.fault << " | " << r.error << " | " << r.latched << " | "
       << r.zero << " | " << r.bound << " | " << r.reaction << " | " << r.counters << " | "
       << r.recovery << " |\n";
  return md.str();
}

TEST(FaultMatrix, EveryFaultOnEveryBackendReachesZeroTorqueCountedAndRecovers) {
  std::vector<Row> rows;
  run_all(sim_specs(), rows);
  run_all(can_specs(), rows);
  run_all(omni_specs(), rows);
  run_all(replay_specs<ReplayQ16Rig>(), rows);
  run_all(replay_specs<ReplayFloatRig>(), rows);
  ASSERT_FALSE(rows.empty());
  const std::string path = output_path();
  std::ofstream out(path);
  ASSERT_TRUE(out.good()) << "cannot write " << path;
  out << markdown(rows);
  out.close();
  EXPECT_TRUE(out.good()) << path;
  std::printf("fault matrix (%zu rows) written to %s\n", rows.size(), path.c_str());
}

}  // namespace
}  // namespace nldo::test
