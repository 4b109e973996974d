// The control loop (nldo_fw/control_loop.hpp) over the simulation backend
// (nldo_hal/sim_backend.hpp):
//  - a plain ControlLoop over SimBackend, set up here from the public pieces, reproduces bit
//    for bit the torque sequence of the section 5 study (host_sim's run_scara_study, which runs
//    the same ControlLoop: this proves the study adds nothing to the loop but supervision and
//    the log), in double, float and Q16.16;
//  - every fault path ends in kFault with zero torque, the right code and counter; fault
//    reset returns to waiting-for-enable; the telemetry ring counts dropped records;
//  - a cycle is allocation-free (counting operator new, as tests/observer/test_allocation.cpp).
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <new>

#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/hal.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"
#include "nldo_sim/scara_study.hpp"
#include "nldo/nldo.hpp"

#include "support/counting_operator_new.hpp"  // this executable's operator new counts

namespace nldo::test {
namespace {

using V4 = Vec<double, 4>;
using fw::LoopError;
using fw::LoopState;

using sim::ScaraPlant;  // host_sim's StickSlipPlant behind the SimBackend plant interface

struct NotABackend {  // no write(): must fail the concept
  using Scalar = double;
  static constexpr int kDof = 4;
  hal::HalStatus configure();
  hal::HalStatus enable();
  hal::HalStatus disable() noexcept;
  hal::HalStatus reset_fault();
  hal::HalStatus read(hal::JointState<double, 4>&) noexcept;
  std::uint64_t now_us() const noexcept;
  const hal::HalCounters& counters() const;
};

static_assert(hal::check_backend<hal::SimBackend<ScaraPlant>>());
static_assert(hal::is_backend_v<hal::SimBackend<ScaraPlant, float>>);
static_assert(!hal::is_backend_v<NotABackend>);
static_assert(!hal::is_backend_v<int>);

const V4 kFinal = sim::scara_pick_and_place_target();

template <class S>
control::Reference<S, 4> reference_at(double duration_s, double t) {
  const control::Reference<double, 4> ref = sim::pick_and_place<4>(kFinal, duration_s, t);
  control::Reference<S, 4> r;
  r.q = ref.q.template cast<S>();
  r.qd = ref.qd.template cast<S>();
  r.qdd = ref.qdd.template cast<S>();
  return r;
}

// The controller configuration of run_scara_study for the NLDO case.
template <class S>
typename control::JointController<model::Scara<S>>::Config study_controller_config(const sim::StudyOptions& o) {
  typename control::JointController<model::Scara<S>>::Config cfg;
  cfg.gains.kp = V4::Constant(2.0).template cast<S>();
  cfg.gains.kv = V4::Constant(1.5).template cast<S>();
  cfg.torque_limit = sim::detail::limit_to<S>(o.torque_limit);
  cfg.observer.y = observer::scalar_gain<4>(o.y);
  cfg.observer.period_s = o.period_s;
  cfg.compensation = control::Compensation::kSharedModel;
  return cfg;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

template <class S>
void expect_loop_reproduces_study() {
  sim::StudyOptions o;
  o.study_case = sim::StudyCase::kNldo;
  o.duration_s = 1.5;
  const sim::StudyResult study = sim::run_scara_study<S>(o);
  ASSERT_TRUE(study.stable) << study.message;
  ASSERT_GT(study.log.size(), 1000u);

  const model::Scara<S> ctl_model;
  const model::Scara<double> nominal;
  const model::Scara<double> plant_model(sim::detail::scaled_lumped(nominal.lumped_parameters(), o.model_error));
  ScaraPlant plant(plant_model, sim::scara_friction_table2(), o.payload_n, o.substeps);
  hal::SimBackendConfig bc;
  bc.period_s = o.period_s;
  using Backend = hal::SimBackend<ScaraPlant, S>;
  using Ctl = control::JointController<model::Scara<S>>;
  Backend backend(plant, bc);
  Ctl ctl(ctl_model);
  auto loop = std::make_unique<fw::ControlLoop<Backend, Ctl, 64>>(backend, ctl);
  ASSERT_EQ(loop->configure({}, study_controller_config<S>(o)), LoopError::kNone);
  ASSERT_EQ(loop->request_enable(), LoopError::kNone);
  if constexpr (fixed::is_q_v<S>) fixed::reset_counters();

  std::size_t mismatches = 0;
  for (std::size_t k = 0; k < study.log.size(); ++k) {
    const double t = static_cast<double>(k) * o.period_s;
    const auto r = loop->cycle(reference_at<S>(o.duration_s, t));
    ASSERT_EQ(r.state, LoopState::kRunning) << "k = " << k << ": " << fw::to_string(r.error);
    ASSERT_FALSE(r.held);
    const V4 u = r.torque.template cast<double>(), th = r.tau_hat.template cast<double>();
    for (int i = 0; i < 4; ++i) {
      if (!same_bits(u(i), study.log[k].u[i]) || !same_bits(th(i), study.log[k].tau_hat[i])) ++mismatches;
      if constexpr (std::is_same_v<S, double>) {
        EXPECT_TRUE(same_bits(loop->last_sample().q(i), study.log[k].q[i]));
      }
    }
    typename fw::ControlLoop<Backend, Ctl, 64>::Record rec;
    loop->telemetry().pop(rec);
  }
  EXPECT_EQ(mismatches, 0u);
  EXPECT_EQ(loop->counters().running_cycles, study.log.size());
  EXPECT_EQ(loop->counters().faults, 0u);
  EXPECT_EQ(loop->telemetry().dropped(), 0u);
  EXPECT_EQ(ctl.counters().faulted_steps, 0u);
}

TEST(ControlLoopStudy, DoubleReproducesTheStudyBitForBit) { expect_loop_reproduces_study<double>(); }
TEST(ControlLoopStudy, FloatReproducesTheStudyBitForBit) { expect_loop_reproduces_study<float>(); }
TEST(ControlLoopStudy, Q16ReproducesTheStudyBitForBit) { expect_loop_reproduces_study<sim::StudyFixed>(); }

// A SCARA rig in double for the fault paths: 1 kHz, timeout 2.5 ms, K = 3.
struct Rig {
  using Backend = hal::SimBackend<ScaraPlant>;
  using Ctl = control::JointController<model::Scara<double>>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16>;

  explicit Rig(const hal::SimBackendConfig& bc = {})
      : plant(model, sim::scara_friction_table2(), 2.0, 10), backend(plant, bc), ctl(model), loop(backend, ctl) {
    options.duration_s = 2.0;
  }

  LoopError configure() { return loop.configure(loop_config, study_controller_config<double>(options)); }
  void start() {
    ASSERT_EQ(configure(), LoopError::kNone);
    ASSERT_EQ(loop.request_enable(), LoopError::kNone);
  }
  Loop::Result cycle() {
    const double t = static_cast<double>(k++) * options.period_s;
    return loop.cycle(reference_at<double>(options.duration_s, t));
  }
  // Runs until the backend's next read is sample `k_next`; returns the last result.
  Loop::Result run_to(std::uint32_t k_next) {
    Loop::Result r;
    while (k < k_next) r = cycle();
    return r;
  }
  void drain() {
    Loop::Record rec;
    while (loop.telemetry().pop(rec)) {
    }
  }

  model::Scara<double> model;
  ScaraPlant plant;
  Backend backend;
  Ctl ctl;
  Loop loop;
  Loop::Config loop_config{};
  sim::StudyOptions options{};
  std::uint32_t k = 0;
};

void expect_safe_fault(const Rig& rig, const Rig::Loop::Result& r, LoopError code) {
  EXPECT_EQ(r.state, LoopState::kFault);
  EXPECT_EQ(r.error, code) << fw::to_string(r.error);
  EXPECT_EQ(rig.loop.state(), LoopState::kFault);
  EXPECT_EQ(rig.loop.last_error(), code);
  EXPECT_TRUE(r.torque.isZero(0.0));
  EXPECT_TRUE(rig.backend.applied_torque().isZero(0.0));
  EXPECT_FALSE(rig.backend.enabled());
  EXPECT_EQ(rig.loop.counters().fault_count(code), 1u);
}

TEST(ControlLoopFaults, NanSampleFaultsWithZeroTorqueAndResetReturnsToWaiting) {
  auto rig = std::make_unique<Rig>();
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kNanSample, 100, 1, 2}));
  rig->start();
  const auto before = rig->run_to(100);
  ASSERT_EQ(before.state, LoopState::kRunning);
  ASSERT_FALSE(rig->backend.applied_torque().isZero(0.0));  // teeth: torque was flowing
  const auto r = rig->cycle();
  expect_safe_fault(*rig, r, LoopError::kNonFiniteSample);
  EXPECT_EQ(rig->loop.counters().faults, 1u);
  EXPECT_EQ(rig->ctl.counters().steps, 100u);  // the controller never saw the NaN
  // Stays faulted, keeps writing zero.
  for (int i = 0; i < 5; ++i) {
    const auto f = rig->cycle();
    EXPECT_EQ(f.state, LoopState::kFault);
    EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  }
  EXPECT_EQ(rig->loop.counters().fault_cycles, 5u);
  EXPECT_EQ(rig->loop.request_enable(), LoopError::kFaultLatched);
  EXPECT_EQ(rig->loop.counters().enable_rejected, 1u);
  // Reset: waiting for enable, zero torque until a new enable request.
  ASSERT_EQ(rig->loop.reset_fault(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kWaitingForEnable);
  EXPECT_EQ(rig->loop.last_error(), LoopError::kNone);
  const auto w = rig->cycle();
  EXPECT_EQ(w.state, LoopState::kWaitingForEnable);
  EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  ASSERT_EQ(rig->loop.request_enable(), LoopError::kNone);
  const auto again = rig->cycle();
  EXPECT_EQ(again.state, LoopState::kRunning);
  EXPECT_TRUE(rig->backend.enabled());
  EXPECT_EQ(rig->loop.counters().fault_resets, 1u);
}

TEST(ControlLoopFaults, StaleSamplesAreHeldUpToKMinusOneThenFault) {
  auto rig = std::make_unique<Rig>();
  ASSERT_EQ(rig->loop_config.max_stale_cycles, 3u);
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kStaleSample, 100, 2, 0}));  // K - 1: tolerated
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kStaleSample, 200, 3, 0}));  // K: fault
  rig->start();
  const auto last_fresh = rig->run_to(100);
  for (int i = 0; i < 2; ++i) {
    const auto h = rig->cycle();
    EXPECT_EQ(h.state, LoopState::kRunning);
    EXPECT_TRUE(h.held);
    EXPECT_TRUE(h.torque == last_fresh.torque);  // zero-order hold, bit for bit
  }
  const auto fresh = rig->cycle();
  EXPECT_FALSE(fresh.held);
  EXPECT_EQ(rig->loop.counters().held_cycles, 2u);
  EXPECT_EQ(rig->loop.counters().stale_samples, 2u);
  EXPECT_EQ(rig->ctl.counters().steps, 101u);  // not stepped on the stale samples
  rig->run_to(202);
  EXPECT_EQ(rig->loop.state(), LoopState::kRunning);
  const auto r = rig->cycle();  // sample 202: the third stale in a row
  expect_safe_fault(*rig, r, LoopError::kStaleSample);
  EXPECT_EQ(rig->loop.counters().stale_samples, 5u);
  EXPECT_EQ(rig->backend.counters().stale_samples, 5u);
}

TEST(ControlLoopFaults, MissingSamplesTimeOut) {
  auto rig = std::make_unique<Rig>();
  ASSERT_EQ(rig->loop_config.timeout_us, 2500u);
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kMissingSample, 100, 2, 0}));  // 2 ms: tolerated
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kMissingSample, 200, 10, 0}));
  rig->start();
  rig->run_to(102);
  EXPECT_EQ(rig->loop.state(), LoopState::kRunning);
  EXPECT_EQ(rig->loop.counters().held_cycles, 2u);
  rig->run_to(202);  // samples 200, 201 missing: ages 1 ms, 2 ms
  EXPECT_EQ(rig->loop.state(), LoopState::kRunning);
  const auto r = rig->cycle();  // sample 202 missing: age 3 ms > 2.5 ms
  EXPECT_EQ(r.read_status, hal::HalStatus::kTimeout);
  expect_safe_fault(*rig, r, LoopError::kSensorTimeout);
  EXPECT_EQ(rig->loop.counters().missing_samples, 5u);
  EXPECT_EQ(rig->backend.counters().lost_samples, 5u);
}

TEST(ControlLoopFaults, DeviceFaultLatchesUntilTheCauseIsGone) {
  auto rig = std::make_unique<Rig>();
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kDeviceFault, 100, 2, 1}));
  rig->start();
  rig->run_to(100);
  const auto r = rig->cycle();
  EXPECT_EQ(r.read_status, hal::HalStatus::kDeviceFault);
  expect_safe_fault(*rig, r, LoopError::kDeviceFault);
  EXPECT_EQ(rig->backend.counters().faults, 1u);
  // The cause persists at sample 100 and 101: the reset fails and the loop stays faulted.
  EXPECT_EQ(rig->loop.reset_fault(), LoopError::kFaultResetFailed);
  EXPECT_EQ(rig->loop.state(), LoopState::kFault);
  rig->cycle();  // sample 101
  EXPECT_EQ(rig->loop.reset_fault(), LoopError::kFaultResetFailed);
  EXPECT_EQ(rig->loop.counters().fault_reset_failures, 2u);
  rig->cycle();  // sample 102: the drive is healthy, but its fault is latched
  EXPECT_EQ(rig->loop.state(), LoopState::kFault);
  ASSERT_EQ(rig->loop.reset_fault(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kWaitingForEnable);
  ASSERT_EQ(rig->loop.request_enable(), LoopError::kNone);
  EXPECT_EQ(rig->cycle().state, LoopState::kRunning);
  EXPECT_EQ(rig->loop.counters().faults, 1u);
}

TEST(ControlLoopFaults, BusErrorFaults) {
  auto rig = std::make_unique<Rig>();
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kBusError, 50, 1, 0}));
  rig->start();
  rig->run_to(50);
  expect_safe_fault(*rig, rig->cycle(), LoopError::kBusError);
}

TEST(ControlLoopFaults, EnableWithoutConfigureFaultsAndTouchesNoHardware) {
  auto rig = std::make_unique<Rig>();
  EXPECT_EQ(rig->loop.state(), LoopState::kBoot);
  EXPECT_EQ(rig->loop.request_enable(), LoopError::kNotConfigured);
  EXPECT_EQ(rig->loop.state(), LoopState::kFault);
  EXPECT_EQ(rig->loop.last_error(), LoopError::kNotConfigured);
  EXPECT_EQ(rig->loop.counters().fault_count(LoopError::kNotConfigured), 1u);
  const auto r = rig->cycle();
  EXPECT_EQ(r.state, LoopState::kFault);
  EXPECT_EQ(r.error, LoopError::kNotConfigured);
  EXPECT_TRUE(r.torque.isZero(0.0));
  EXPECT_FALSE(rig->backend.configured());
  EXPECT_FALSE(rig->backend.enabled());
  EXPECT_EQ(rig->backend.counters().reads + rig->backend.counters().writes, 0u);
  // configure is refused in kFault; reset goes back to boot, then the normal bring-up works.
  EXPECT_EQ(rig->configure(), LoopError::kWrongState);
  ASSERT_EQ(rig->loop.reset_fault(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kBoot);
  ASSERT_EQ(rig->configure(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kConfigured);
  EXPECT_EQ(rig->cycle().state, LoopState::kWaitingForEnable);
  ASSERT_EQ(rig->loop.request_enable(), LoopError::kNone);
  EXPECT_EQ(rig->cycle().state, LoopState::kRunning);
}

TEST(ControlLoopFaults, EnablingAnUnhomedArmFaults) {
  hal::SimBackendConfig bc;
  bc.homed = false;
  auto rig = std::make_unique<Rig>(bc);
  ASSERT_EQ(rig->configure(), LoopError::kNone);
  EXPECT_EQ(rig->cycle().state, LoopState::kWaitingForEnable);  // unhomed is fine while off
  ASSERT_EQ(rig->loop.request_enable(), LoopError::kNone);
  expect_safe_fault(*rig, rig->cycle(), LoopError::kNotHomed);
}

TEST(ControlLoopStates, BootIdlesAndDisableReturnsToWaitingWithZeroTorque) {
  auto rig = std::make_unique<Rig>();
  const auto idle = rig->cycle();  // before configure: not a fault, the backend is not touched
  EXPECT_EQ(idle.state, LoopState::kBoot);
  EXPECT_EQ(idle.error, LoopError::kNotConfigured);
  EXPECT_EQ(rig->loop.counters().faults, 0u);
  EXPECT_EQ(rig->backend.counters().reads, 0u);
  rig->k = 0;
  rig->start();
  rig->run_to(50);
  ASSERT_EQ(rig->loop.state(), LoopState::kRunning);
  ASSERT_FALSE(rig->backend.applied_torque().isZero(0.0));
  EXPECT_EQ(rig->loop.request_disable(), LoopError::kNone);
  EXPECT_EQ(rig->loop.state(), LoopState::kWaitingForEnable);
  EXPECT_TRUE(rig->backend.applied_torque().isZero(0.0));
  EXPECT_FALSE(rig->backend.enabled());
  const auto w = rig->cycle();
  EXPECT_EQ(w.state, LoopState::kWaitingForEnable);
  EXPECT_TRUE(w.torque.isZero(0.0));
  EXPECT_EQ(rig->loop.counters().faults, 0u);
  EXPECT_EQ(rig->loop.reset_fault(), LoopError::kWrongState);  // nothing to reset
}

TEST(ControlLoopConfig, InvalidConfigurationsAreRejectedWithoutFault) {
  auto rig = std::make_unique<Rig>();
  rig->loop_config.max_stale_cycles = 0;
  EXPECT_EQ(rig->configure(), LoopError::kConfigRejected);
  rig->loop_config = {};
  rig->loop_config.enable_mask = 1u << 4;  // no such joint
  EXPECT_EQ(rig->configure(), LoopError::kConfigRejected);
  EXPECT_EQ(rig->loop.state(), LoopState::kBoot);
  EXPECT_EQ(rig->loop.counters().config_rejected, 2u);
  EXPECT_EQ(rig->loop.counters().faults, 0u);

  hal::SimBackendConfig bc;
  bc.period_s = 1.5e-7;  // not a whole number of microseconds
  auto bad = std::make_unique<Rig>(bc);
  EXPECT_EQ(bad->configure(), LoopError::kBackendConfigFailed);
  EXPECT_EQ(bad->loop.backend_config_status(), hal::HalStatus::kInvalidConfig);
}

TEST(ControlLoopTelemetry, RingCountsDroppedRecords) {
  auto rig = std::make_unique<Rig>();
  rig->start();
  rig->run_to(40);  // 40 records into a ring of 16, nobody draining
  EXPECT_EQ(rig->loop.telemetry().size(), 16u);
  EXPECT_EQ(rig->loop.telemetry().pushed(), 16u);
  EXPECT_EQ(rig->loop.telemetry().dropped(), 24u);
  Rig::Loop::Record rec;
  for (std::uint32_t i = 0; i < 16; ++i) {
    ASSERT_TRUE(rig->loop.telemetry().pop(rec));
    EXPECT_EQ(rec.cycle, i);  // the oldest are kept, the newest were dropped
    EXPECT_EQ(rec.state, LoopState::kRunning);
  }
  EXPECT_FALSE(rig->loop.telemetry().pop(rec));
  rig->cycle();
  ASSERT_TRUE(rig->loop.telemetry().pop(rec));
  EXPECT_EQ(rec.cycle, 40u);
  EXPECT_EQ(rec.time_us, 40000u);
  EXPECT_EQ(rig->loop.telemetry().dropped(), 24u);
}

// Wrap-around. The ring's indices and its pushed()/dropped() are modular 32-bit: started
// 5 records before 2^32, the ring keeps its order, size and drop count across the wrap.
TEST(ControlLoopWrapAround, TelemetryRingIsSeamlessAcrossItsIndexWrap) {
  const std::uint32_t start = UINT32_MAX - 4u;
  auto ring = std::make_unique<fw::TelemetryRing<std::uint32_t, 8>>(start, start);
  std::uint32_t next_in = 0, next_out = 0;
  for (int round = 0; round < 4; ++round) {  // 4 x (fill 8, drop 2, drain 8): indices cross 2^32
    for (int i = 0; i < 8; ++i) ASSERT_TRUE(ring->push(next_in++));
    EXPECT_EQ(ring->size(), 8u);
    EXPECT_FALSE(ring->push(999u));
    EXPECT_FALSE(ring->push(999u));
    std::uint32_t v = 0;
    for (int i = 0; i < 8; ++i) {
      ASSERT_TRUE(ring->pop(v));
      EXPECT_EQ(v, next_out++);
    }
    EXPECT_FALSE(ring->pop(v));
    EXPECT_EQ(ring->size(), 0u);
  }
  EXPECT_EQ(ring->pushed() - start, 32u);  // modular: the difference of two readings
  EXPECT_EQ(ring->dropped() - start, 8u);
  EXPECT_LT(ring->pushed(), start);        // teeth: the count did wrap
}

// The loop compares sample counters for equality only, and the sim backend's clock is 64-bit:
// a run whose 32-bit sample counter wraps and whose sample index passes 2^32 (where a 32-bit
// index would send the timestamps back to 0, a kMalformedSample) gives the same torques, bit
// for bit, as the same run from power-on, with no sample judged stale.
TEST(ControlLoopWrapAround, SampleCounterAndClockWrapChangeNothing) {
  hal::SimBackendConfig near_wrap;
  near_wrap.first_sample_index = (std::uint64_t{1} << 32) - 150u;
  near_wrap.first_sample_counter = UINT32_MAX - 99u;
  auto from_zero = std::make_unique<Rig>();
  auto across = std::make_unique<Rig>(near_wrap);
  from_zero->start();
  across->start();
  for (int k = 0; k < 300; ++k) {
    const auto a = from_zero->cycle();
    const auto b = across->cycle();
    ASSERT_EQ(b.state, LoopState::kRunning) << "k = " << k << ": " << fw::to_string(b.error);
    ASSERT_FALSE(b.held);
    for (int i = 0; i < 4; ++i) ASSERT_TRUE(same_bits(a.torque(i), b.torque(i))) << "k = " << k;
    from_zero->drain();
    across->drain();
  }
  EXPECT_LT(across->loop.last_sample().sample_counter, 300u);          // the counter wrapped
  EXPECT_GT(across->backend.sample_index(), std::uint64_t{1} << 32);   // the index passed 2^32
  EXPECT_EQ(across->loop.counters().stale_samples, 0u);
  EXPECT_EQ(across->loop.counters().faults, 0u);
  EXPECT_EQ(across->loop.counters().running_cycles, 300u);
}

// Every LoopCounters and HalCounters field is an EventCount (64-bit): none wraps in 10 years.
static_assert(sizeof(fw::LoopCounters) == sizeof(EventCount) * (12 + code_count<LoopError>()));
static_assert(sizeof(hal::HalCounters) == sizeof(EventCount) * 9);

TEST(ControlLoopAllocation, CountingHookSeesAnAllocation) {
  g_allocations = 0;
  g_counting = true;
  int* p = new int(3);
  g_counting = false;
  delete p;
  EXPECT_EQ(g_allocations.load(), 1);
}

TEST(ControlLoopAllocation, CyclesFaultsAndResetsAreAllocationFree) {
  auto rig = std::make_unique<Rig>();
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kNanSample, 300, 1, 0}));
  ASSERT_TRUE(rig->backend.inject({hal::SimFault::kStaleSample, 100, 2, 0}));
  rig->start();
  const auto ref = reference_at<double>(2.0, 0.5);
  Rig::Loop::Record rec;
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 1000; ++k) {
    rig->loop.cycle(ref);
    rig->loop.telemetry().pop(rec);
    if (rig->loop.state() == LoopState::kFault) {
      rig->loop.reset_fault();
      rig->loop.request_enable();
    }
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(rig->loop.counters().faults, 1u);
  EXPECT_EQ(rig->loop.state(), LoopState::kRunning);
}

}  // namespace
}  // namespace nldo::test
