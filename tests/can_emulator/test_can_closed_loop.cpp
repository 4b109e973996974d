// The whole closed loop over CAN, in one thread and in simulated time:
//   ControlLoop + JointController (the SCARA study's NLDO case) -> CanBackend (the CiA 402
//   master) -> LoopbackBus -> DriveEmulator (4 CST drives) -> the SCARA StickSlipPlant,
// for the full pick-and-place (T = 10 s at 1 kHz), compared with the same controller over the
// simulation backend (SimBackend) on the same plant.
//
// Timing: the master's write() sends RPDO(u_k) then SYNC; the drives apply u_k at that SYNC
// and sample their TPDOs at it, and the next read() gets them. So the sample the controller
// uses at cycle k+1 is the plant at the SYNC of cycle k, and u_k acts over the period after
// it: x_{k+1} = Phi(x_k, u_{k-1}), one period more delay than SimBackend's x_{k+1} = Phi(x_k,
// u_k). The reference that differs from the CAN loop ONLY by the CAN quantisation is therefore
// SimBackend over a plant that applies each torque one period late (DelayedPlant below); the
// plain SimBackend run is reported too (the delay's own effect).
#include <gtest/gtest.h>

#include <cmath>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>

#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/loopback_bus.hpp"
#include "nldo_hal/sim_backend.hpp"
#include "nldo_sim/can/drive_emulator.hpp"
#include "nldo_sim/can/master_config_bridge.hpp"
#include "nldo_sim/can/pumped_transport.hpp"
#include "nldo_sim/can/scara_coupling.hpp"
#include "nldo_sim/scara_study.hpp"
#include "scara_can_rig.hpp"

namespace nldo::test {
namespace {

using namespace can_rig;
using Bus = hal::can::LoopbackBus<1024, 4>;
using Endpoint = Bus::Endpoint;
using Emu = sim::can::DriveEmulator<4, Endpoint>;

using Pump = sim::can::EmulatorPump<Emu, Coupling>;
using Transport = sim::can::PumpedTransport<Endpoint, Pump>;
using Backend = hal::can::CanBackend<4, double, Transport, sim::can::SimClock>;
using CanLoop = fw::ControlLoop<Backend, Ctl, 16>;

// The CAN side of the closed loop, configured and enabled: plant, emulated drives, pumped
// loopback bus, master, controller.
struct CanRig {
  explicit CanRig(const hal::can::CanMasterConfig& m) : machine(m) {}
  // configure() and enable() through the loop; false (with a gtest failure) if refused.
  bool start(double y) {
    if (!bus->attach(master_ep) || !bus->attach(drive_ep)) return false;
    Emu::Config ec;
    if (!sim::can::emulator_config_from(machine, ec)) return false;
    Endpoint* drive_buses[] = {&drive_ep};
    if (!emu->configure(ec, drive_buses, 1).ok()) return false;
    coupling.publish(*emu);
    emu->power_on();
    transport = std::make_unique<Transport>(master_ep, Pump{&time, emu.get(), &coupling});
    Transport* transports[] = {transport.get()};
    backend = std::make_unique<Backend>(machine, transports, 1, sim::can::SimClock{&time});
    loop = std::make_unique<CanLoop>(*backend, ctl);
    const fw::LoopError ce = loop->configure({}, nldo_config(y));
    EXPECT_EQ(ce, fw::LoopError::kNone) << backend->last_error().detail.c_str();
    if (ce != fw::LoopError::kNone) return false;
    configured_at_us = time.now_us;
    emu->poll(time.now_us, coupling);  // the drives answer configure()'s first SYNC
    const fw::LoopError ee = loop->request_enable();
    EXPECT_EQ(ee, fw::LoopError::kNone) << backend->last_error().detail.c_str();
    return ee == fw::LoopError::kNone;
  }
  // The whole manoeuvre, the drives polled after every cycle (RPDOs + SYNC of its write()).
  RunResult run(double until_s = kDurationS) {
    return run_maneuver(
        *loop,
        [&] {
          emu->poll(time.now_us, coupling);
          time.now_us += 1000;
        },
        until_s);
  }

  hal::can::CanMasterConfig machine;
  const model::Scara<double> plant_model;
  Plant plant{plant_model, sim::scara_friction_table2(), 2.0, 10};
  Coupling coupling{plant, kPeriodS, sim::can::PlantClock::kSync};
  sim::can::SimTime time;
  std::unique_ptr<Bus> bus = std::make_unique<Bus>();
  Endpoint master_ep, drive_ep;
  std::unique_ptr<Emu> emu = std::make_unique<Emu>();
  std::unique_ptr<Transport> transport;
  std::unique_ptr<Backend> backend;
  const model::Scara<double> ctl_model;
  Ctl ctl{ctl_model};
  std::unique_ptr<CanLoop> loop;
  std::uint64_t configured_at_us = 0;
};

// No lost or malformed frame, every cycle of the manoeuvre fresh, nothing clamped.
void expect_every_cycle_fresh(const RunResult& can, const hal::can::CanCounters& cc, const Endpoint& master_ep, const Endpoint& drive_ep) {
  EXPECT_EQ(can.cycles, 10001);
  EXPECT_EQ(can.loop.held_cycles, 0u);
  EXPECT_EQ(can.loop.stale_samples, 0u);
  EXPECT_EQ(can.loop.missing_samples, 0u);
  EXPECT_EQ(can.loop.faults, 0u);
  EXPECT_EQ(cc.complete_samples, 4u * static_cast<std::uint32_t>(can.cycles));
  EXPECT_EQ(cc.missed_tpdo_cycles, 0u);
  EXPECT_EQ(cc.wrong_length, 0u);
  EXPECT_EQ(cc.unknown_ids, 0u);
  EXPECT_EQ(cc.tx_failures, 0u);
  EXPECT_EQ(cc.torque_saturations, 0u);
  EXPECT_EQ(cc.torque_limited, 0u);
  EXPECT_EQ(master_ep.rx_overflows(), 0u);
  EXPECT_EQ(drive_ep.rx_overflows(), 0u);
}

TEST(CanClosedLoop, ScaraPickAndPlaceOverCanFdMatchesTheInProcessSimulation) {
  constexpr double kY = 40.0;
  const model::Scara<double> plant_model;
  const sim::FrictionModel<4> friction = sim::scara_friction_table2();

  // --- the CAN run ---
  CanRig rig(scara_fd_machine());
  ASSERT_TRUE(rig.start(kY));
  const hal::can::CanMasterConfig& machine = rig.machine;
  auto& bus = rig.bus;
  auto& emu = rig.emu;
  auto& backend = rig.backend;
  Endpoint& master_ep = rig.master_ep;
  Endpoint& drive_ep = rig.drive_ep;
  sim::can::SimTime& time = rig.time;
  const std::uint64_t configured_at_us = rig.configured_at_us;
  const std::uint32_t frames_before = bus->frames_on_bus();
  std::uint32_t beats_before = 0;
  for (int i = 0; i < 4; ++i) beats_before += emu->counters(i).heartbeats_sent;
  const std::uint64_t run_start_us = time.now_us;
  const RunResult can = rig.run();
  ASSERT_TRUE(can.ok) << can.message << " " << backend->last_error().detail.c_str();
  const double run_s = static_cast<double>(time.now_us - run_start_us) * 1e-6;
  const std::uint32_t frames = bus->frames_on_bus() - frames_before;

  const hal::can::CanCounters& cc = backend->can_counters();
  // --- the in-process references on fresh plants ---
  Plant ref_plant(plant_model, friction, 2.0, 10);
  DelayedPlant delayed(ref_plant);
  Plant plain_plant(plant_model, friction, 2.0, 10);
  const RunResult plain = run_sim_backend(plain_plant, kY);
  const RunResult ref = run_sim_backend(delayed, kY);
  ASSERT_TRUE(ref.ok) << ref.message;
  ASSERT_TRUE(plain.ok) << plain.message;

  std::printf("CAN FD closed loop: %ld cycles in %.3f s simulated (configure %.1f ms, enable handshake included)\n", can.cycles,
              run_s, static_cast<double>(configured_at_us) * 1e-3);
  std::printf("  frames on the bus %u = %.0f frames/s; TPDOs %" PRIu64 ", complete samples %" PRIu64 ", missed %" PRIu64
              ", wrong length %" PRIu64 ", unknown %" PRIu64 "\n",
              frames, static_cast<double>(frames) / run_s, cc.tpdos, cc.complete_samples, cc.missed_tpdo_cycles, cc.wrong_length,
              cc.unknown_ids);
  for (int i = 0; i < 4; ++i)
    std::printf("  joint %d RMS: CAN %.6e  delayed SimBackend %.6e  SimBackend %.6e  (max |u| %.3g)\n", i + 1, can.rms(i),
                ref.rms(i), plain.rms(i), can.max_abs_u(i));

  expect_every_cycle_fresh(can, cc, master_ep, drive_ep);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(emu->counters(i).rpdos_malformed, 0u);
    EXPECT_EQ(emu->counters(i).torque_limited_syncs, 0u);
    EXPECT_EQ(emu->counters(i).position_overflows, 0u);
  }
  EXPECT_EQ(emu->bus_counters(0).rx_malformed, 0u);
  EXPECT_EQ(emu->bus_counters(0).tx_dropped, 0u);
  // Per period on one FD bus: 4 RPDOs + SYNC + 4 TPDOs = 9 frames, for every cycle and the 3
  // handshake periods of enable() (shutdown, switch on, enable operation), plus the heartbeats
  // (4 drives x 100 ms); nothing else, nothing lost.
  std::uint32_t beats = 0;
  for (int i = 0; i < 4; ++i) beats += emu->counters(i).heartbeats_sent;
  beats -= beats_before;
  EXPECT_EQ(frames, 9u * static_cast<std::uint32_t>(can.cycles + 3) + beats);
  EXPECT_NEAR(static_cast<double>(beats), 4.0 * run_s / 0.1, 4.0);
  EXPECT_EQ(cc.heartbeats, beats);
  EXPECT_EQ(cc.emcy, 0u);

  // Tracking: CAN against the delayed in-process run. The two loops differ only by the CAN
  // quantisation: the torque rounded to 1 per mille of the rated torque (|w_i| <= LSB_i / 2,
  // LSB_i = rated_torque_mnm * 1e-6 * 2 pi / joint_per_motor_rev: 0.127, 0.0512 N.m, 0.1005 N,
  // 0.008 N.m) and the positions/velocities to one increment (<= 9.6e-7 rad or 1.5e-7 m).
  // Torque error w -> tracking error, linearised with M frozen and M^ = M: the CTC gives
  // e'' + Kv e' + Kp e = M^-1 (tau_d^ - tau_d - w), and the observer (L = Y M^-1, y I) sees w as
  // part of the disturbance: tau_d^ - tau_d - w = -s (sI + Y M^-1)^-1 (tau_d + w). So
  //   e = -(s^2 + Kv s + Kp)^-1 (sM + y I)^-1 s w,  ||(j w M + y I)^-1|| <= 1/y (M = M^T > 0),
  // and |s / (s^2 + 1.5 s + 2)| <= 2/3 (its peak, at w = sqrt 2): ||e||_rms <= (2/3)/y ||w||_rms
  // with ||w||_rms <= sqrt(sum_i (LSB_i/2)^2) = 0.0849. A position quantum enters at most
  // directly (the measured q is what is averaged) plus through the complementary sensitivity
  // (Kv s + Kp)/(s^2 + Kv s + Kp) (peak < 1.5): <= 2.5 LSB_q / 2. By the triangle inequality of
  // the RMS, |RMS_can - RMS_ref| <= RMS(e_can - e_ref) <= the sum. (Sampling, the stick-slip
  // friction and the varying M are outside the linear argument; the measured differences are
  // well inside: see the report printed above.)
  double w2 = 0.0;
  for (int i = 0; i < 4; ++i) w2 += 0.25 * emu->scaling(i).torque_lsb() * emu->scaling(i).torque_lsb();
  EXPECT_NEAR(std::sqrt(w2), 0.0849, 5e-4);  // the figure in the comment
  const V4 tolerance = rms_tolerance(machine, kY);  // the sum above (scara_can_rig.hpp)
  for (int i = 0; i < 4; ++i) {
    const double tol = tolerance(i);
    EXPECT_NEAR(can.rms(i), ref.rms(i), tol) << "joint " << i + 1;
    std::printf("  joint %d |RMS_can - RMS_delayed| = %.3e (tolerance %.3e)\n", i + 1, std::fabs(can.rms(i) - ref.rms(i)), tol);
  }
}

// The master's sample counter is modular (32 bit, 49.7 days at 1 kHz) and the loop compares it
// for equality only: the same closed loop started 150 samples before its wrap runs bit for bit
// as the one started at 0.
TEST(CanClosedLoop, SampleCounterWrapChangesNothing) {
  constexpr double kY = 40.0;
  constexpr double kUntilS = 0.5;  // 501 cycles: the wrap at cycle 151
  CanRig from_zero(scara_fd_machine());
  hal::can::CanMasterConfig near_wrap_machine = scara_fd_machine();
  near_wrap_machine.first_sample_counter = 0xFFFFFFFFu - 150u;
  CanRig near_wrap(near_wrap_machine);
  ASSERT_TRUE(from_zero.start(kY));
  ASSERT_TRUE(near_wrap.start(kY));
  const RunResult a = from_zero.run(kUntilS);
  const RunResult b = near_wrap.run(kUntilS);
  ASSERT_TRUE(a.ok) << a.message;
  ASSERT_TRUE(b.ok) << b.message;
  EXPECT_EQ(a.cycles, 501);
  EXPECT_EQ(b.cycles, a.cycles);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(b.rms(i), a.rms(i)) << "joint " << i + 1;  // bit for bit
    EXPECT_EQ(b.max_abs_u(i), a.max_abs_u(i)) << "joint " << i + 1;
  }
  EXPECT_EQ(b.loop.stale_samples, 0u);
  EXPECT_EQ(b.loop.held_cycles, 0u);
  EXPECT_EQ(b.loop.faults, 0u);
  // The counter did wrap: the run started at 2^32 - 151 ends that far (mod 2^32) from the run
  // started at 0, and below it.
  const std::uint32_t last_a = from_zero.loop->last_sample().sample_counter;
  const std::uint32_t last_b = near_wrap.loop->last_sample().sample_counter;
  EXPECT_EQ(static_cast<std::uint32_t>(last_b - near_wrap_machine.first_sample_counter), last_a);
  EXPECT_LT(last_b, last_a);
}

// The timing of CiA 402 CST (above) costs one period of delay. The study's Y = 95.8 I is
// stable at 1 kHz without it (dt lambda_max(Y M^-1) = 1.67 < 2) but not with it: the simple
// recursion of the observer error with one step of delay, x_{k+1} = x_k - a x_{k-1}, is stable
// only for a = dt lambda_max(Y M^-1) < 1 (Y < 57.4 I here). The in-process loop with the
// delayed plant diverges with Y = 95.8 and holds with the Y = 40 used over CAN.
TEST(CanClosedLoop, TheCstDelayHalvesTheObserverGainLimit) {
  const model::Scara<double> plant_model;
  // Seconds the delayed loop runs before it faults (duration_s: survived), through the same
  // run_sim_backend as the references above.
  auto run = [&](double y, double duration_s) {
    Plant plant(plant_model, sim::scara_friction_table2(), 2.0, 10);
    DelayedPlant delayed(plant);
    const RunResult r = run_sim_backend(delayed, y, duration_s);
    EXPECT_NE(r.message, "loop configuration refused");
    return r.ok ? duration_s : static_cast<double>(r.cycles) * kPeriodS;
  };
  EXPECT_LT(run(95.8, 2.0), 2.0);  // faults (non-finite sample) at about 1.07 s
  EXPECT_EQ(run(40.0, 2.0), 2.0);
}

// timing.cycle = sync_before_read: read() sends the SYNC and collects the TPDOs sampled at it,
// write() sends event-driven RPDOs that the drives apply on reception. The sample of cycle k is
// the plant at that SYNC and u_k acts over the period after it: SimBackend's zero-order hold,
// without the CST delay. So the study's Y = 95.8 I (dt lambda_max = 1.67 < 2), which diverges
// with sync_after_write (above), now runs the whole manoeuvre over CAN, and the CAN run
// matches the PLAIN SimBackend run within the quantisation bound of the first test.
TEST(CanClosedLoop, SyncBeforeReadRemovesTheCstDelay) {
  constexpr double kY = 95.8;
  hal::can::CanMasterConfig machine = scara_fd_machine();
  machine.timing.cycle = hal::can::CanCycle::kSyncBeforeRead;
  machine.timing.tpdo_wait_us = 500;  // the worst case SYNC + 4 FD TPDOs + one EMCY is 445.2 us here
  CanRig rig(machine);
  ASSERT_TRUE(rig.start(kY));
  // The drives were configured with event-driven RPDOs (0x1400 sub 2 = 255).
  for (int i = 0; i < 4; ++i) EXPECT_EQ(rig.emu->rpdo(i, 0).transmission, 255) << "drive " << i;
  const std::uint32_t frames_before = rig.bus->frames_on_bus();
  std::uint32_t beats = 0;
  for (int i = 0; i < 4; ++i) beats -= rig.emu->counters(i).heartbeats_sent;
  const RunResult can = rig.run();
  for (int i = 0; i < 4; ++i) beats += rig.emu->counters(i).heartbeats_sent;
  ASSERT_TRUE(can.ok) << can.message << " " << rig.backend->last_error().detail.c_str();
  const hal::can::CanCounters& cc = rig.backend->can_counters();
  expect_every_cycle_fresh(can, cc, rig.master_ep, rig.drive_ep);
  // Per cycle still 9 frames (SYNC + 4 TPDOs in read(), 4 RPDOs in write()), plus the enable
  // handshake inside the first cycle: 2 periods of 9 frames (not 3 as with synchronous RPDOs:
  // a type-255 controlword acts on reception, so the TPDO of the same SYNC shows the new state)
  // and the 4 zero-torque RPDOs that end enable(); plus the heartbeats. Nothing else, nothing lost.
  const std::uint32_t frames = rig.bus->frames_on_bus() - frames_before;
  EXPECT_EQ(frames, 9u * static_cast<std::uint32_t>(can.cycles + 2) + 4u + beats);
  EXPECT_NEAR(static_cast<double>(beats), 4.0 * 10.0 / 0.1, 8.0);  // 4 drives x 100 ms over ~10 s

  const model::Scara<double> plant_model;
  Plant plain_plant(plant_model, sim::scara_friction_table2(), 2.0, 10);
  const RunResult plain = run_sim_backend(plain_plant, kY);
  ASSERT_TRUE(plain.ok) << plain.message;
  const V4 tolerance = rms_tolerance(machine, kY);  // the quantisation bound (first test)
  for (int i = 0; i < 4; ++i) {
    std::printf("  joint %d RMS: CAN sync_before_read %.6e  SimBackend %.6e  |diff| %.3e (tolerance %.3e)\n", i + 1, can.rms(i),
                plain.rms(i), std::fabs(can.rms(i) - plain.rms(i)), tolerance(i));
    EXPECT_NEAR(can.rms(i), plain.rms(i), tolerance(i)) << "joint " << i + 1;
  }
}

}  // namespace
}  // namespace nldo::test
