// CanBackend (the CiA 402 master) against scripted fake drives over the in-memory LoopbackBus:
// start-up, enable, the cycle's scaling and framing, every fault path, allocation-free cycle.
// The transport of the test is a LoopbackBus endpoint behind sim::can::PumpedTransport (with
// PumpOnSend::kYes): the fake drives answer after every send and a manual clock advances while
// the master waits (the master code under test is the real one).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <string>

#include "fake_cia402_drive.hpp"
#include "nldo/control/joint_controller.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/fixed/q_eigen.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/observer/special_cases.hpp"
#include "nldo_fw/control_loop.hpp"
#include "nldo_hal/can/can_backend.hpp"
#include "nldo_hal/can/can_config_json.hpp"
#include "nldo_hal/can/can_error_frame.hpp"
#include "nldo_sim/can/pumped_transport.hpp"
#include "support/counting_operator_new.hpp"

namespace nldo::hal::can {
namespace {

using test::Bus;
using test::FakeDrive;
using DS = cia402::DriveState;

struct Rig;

// The PumpedTransport's pump: simulated time passes, then the drives answer.
struct RigPump {
  Rig* rig = nullptr;
  void operator()(std::uint32_t elapsed_us) noexcept;
};

struct Rig {
  std::uint64_t now = 0;
  Bus bus[2];
  Bus::Endpoint master[2];
  FakeDrive drive[4];

  using Transport = ::nldo::sim::can::PumpedTransport<Bus::Endpoint, RigPump>;
  struct Clock {
    const Rig* rig = nullptr;
    std::uint64_t now_us() const noexcept { return rig->now; }
  };

  static constexpr auto kAnswerEverySend = ::nldo::sim::can::PumpOnSend::kYes;
  Transport tr[2] = {{master[0], RigPump{this}, kAnswerEverySend}, {master[1], RigPump{this}, kAnswerEverySend}};
  Transport* tp[2] = {&tr[0], &tr[1]};

  // drive d on bus drive_bus[d], node d + 1.
  Rig(const CanMasterConfig& c) {
    for (int b = 0; b < 2; ++b) {
      bus[b].attach(master[b]);
      master[b].set_fd_enabled(c.interfaces[b < c.interface_count ? b : 0].fd);
    }
    for (int d = 0; d < c.drive_count; ++d) {
      drive[d].node = c.drives[d].node_id;
      drive[d].rated_torque_mnm = c.drives[d].rated_torque_mnm;
      drive[d].fd = c.interfaces[c.drives[d].interface].fd;
      drive[d].attach(bus[c.drives[d].interface]);
    }
  }
  // A frame the master receives at the next pump (inside configure(), after its drain).
  CanFrame next_received{};
  bool has_next_received = false;
  // The drives read what they were sent and answer (heartbeats when due).
  void pump() noexcept {
    if (has_next_received) {
      master[0].inject_received(next_received);
      has_next_received = false;
    }
    for (FakeDrive& d : drive) d.process(now);
  }
  Clock clock() const { return Clock{this}; }
};

void RigPump::operator()(std::uint32_t elapsed_us) noexcept {
  rig->now += elapsed_us;
  rig->pump();
}

using Backend = CanBackend<4, double, Rig::Transport, Rig::Clock>;
static_assert(check_backend<Backend>());
static_assert(check_backend<CanBackend<4, float, Rig::Transport, Rig::Clock>>());
static_assert(check_backend<CanBackend<4, fixed::Q<16>, Rig::Transport, Rig::Clock>>());

std::string config_path(const char* name) { return std::string(NLDO_CAN_CONFIG_DIR) + "/" + name; }

CanMasterConfig load(const char* name) {
  CanMasterConfig c;
  const ConfigError e = load_can_config(config_path(name).c_str(), c);
  EXPECT_TRUE(e.ok()) << e.detail.c_str();
  return c;
}

struct Fixture {
  CanMasterConfig config;
  std::unique_ptr<Rig> rig;
  std::unique_ptr<Backend> backend;
  explicit Fixture(const CanMasterConfig& c) : config(c), rig(std::make_unique<Rig>(c)) {
    backend = std::make_unique<Backend>(config, rig->tp, config.interface_count, rig->clock());
  }
  // One control period: read, write, time passes.
  HalStatus cycle(Backend::State& s, const Backend::Command& cmd, HalStatus* write_status = nullptr) {
    const HalStatus r = backend->read(s);
    const HalStatus w = backend->write(cmd);
    if (write_status) *write_status = w;
    rig->now += config.timing.period_us;
    rig->pump();  // heartbeats
    return r;
  }
  void start() {
    ASSERT_EQ(backend->configure(), HalStatus::kOk) << backend->last_error().detail.c_str();
    ASSERT_EQ(backend->enable(), HalStatus::kOk) << backend->last_error().detail.c_str();
  }
};

Backend::Command torque_all(double t0, double t1, double t2, double t3) {
  Backend::Command c;
  c.torque << t0, t1, t2, t3;
  c.enable_mask = 0xF;
  return c;
}

// ---- start-up --------------------------------------------------------------------------------------
TEST(CanBackendStartup, ConfiguresEveryDriveAsTheMappingSays) {
  Fixture f(load("scara_classic_two_buses.json"));
  ASSERT_EQ(f.backend->configure(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  for (int d = 0; d < 4; ++d) {
    const FakeDrive& v = f.rig->drive[d];
    const std::uint32_t node = v.node;
    EXPECT_EQ(v.mode, 10) << d;          // CST
    EXPECT_EQ(v.heartbeat_ms, 100) << d;
    EXPECT_TRUE(v.operational) << d;     // NMT start
    // RPDO1: controlword + target torque, every SYNC.
    EXPECT_EQ(v.rpdo[0].cob, 0x200u + node);
    EXPECT_EQ(v.rpdo[0].transmission, 1);
    ASSERT_EQ(v.rpdo[0].count, 2);
    EXPECT_EQ(v.rpdo[0].entries[0], 0x60400010u);
    EXPECT_EQ(v.rpdo[0].entries[1], 0x60710010u);
    // TPDO1: statusword + position; TPDO2: velocity; TPDO3/4 and RPDO2..4 disabled.
    EXPECT_EQ(v.tpdo[0].cob, 0x180u + node);
    ASSERT_EQ(v.tpdo[0].count, 2);
    EXPECT_EQ(v.tpdo[0].entries[0], 0x60410010u);
    EXPECT_EQ(v.tpdo[0].entries[1], 0x60640020u);
    EXPECT_EQ(v.tpdo[1].cob, 0x280u + node);
    ASSERT_EQ(v.tpdo[1].count, 1);
    EXPECT_EQ(v.tpdo[1].entries[0], 0x606C0020u);
    EXPECT_EQ(v.tpdo[1].transmission, 1);
    for (int p = 1; p < 4; ++p) EXPECT_NE(v.rpdo[p].cob & 0x80000000u, 0u) << d << " rpdo " << p;
    for (int p = 2; p < 4; ++p) EXPECT_NE(v.tpdo[p].cob & 0x80000000u, 0u) << d << " tpdo " << p;
  }
  EXPECT_FALSE(f.backend->enabled());
  // Drives 1, 2 on can0 and 3, 4 on can1: the master's frames went to the right bus only.
  EXPECT_GT(f.rig->master[0].frames_sent(), 0u);
  EXPECT_GT(f.rig->master[1].frames_sent(), 0u);
  EXPECT_EQ(f.backend->bus_load().interfaces[0].drives, 2);
}

TEST(CanBackendStartup, EnableWalksTheStateMachineToOperationEnabled) {
  Fixture f(load("scara_classic_two_buses.json"));
  ASSERT_EQ(f.backend->configure(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  const std::uint64_t t0 = f.rig->now;
  ASSERT_EQ(f.backend->enable(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  for (int d = 0; d < 4; ++d) EXPECT_EQ(f.rig->drive[d].state, DS::kOperationEnabled) << d;
  EXPECT_TRUE(f.backend->enabled());
  // shutdown, switch on, enable operation, confirm: 4 SYNC periods (one transition each).
  EXPECT_LE(f.rig->now - t0, 5u * f.config.timing.period_us);
  EXPECT_GE(f.rig->now - t0, 3u * f.config.timing.period_us);
}

TEST(CanBackendStartup, EnableTimesOutWithTheStuckDriveNamed) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.rig->drive[2].refuses_enable = true;
  ASSERT_EQ(f.backend->configure(), HalStatus::kOk);
  EXPECT_EQ(f.backend->enable(), HalStatus::kTimeout);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "drives[2]"), nullptr) << f.backend->last_error().detail.c_str();
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "switched on"), nullptr) << f.backend->last_error().detail.c_str();
  EXPECT_FALSE(f.backend->enabled());
}

TEST(CanBackendStartup, EnableRefusesADriveInFault) {
  Fixture f(load("scara_classic_two_buses.json"));
  ASSERT_EQ(f.backend->configure(), HalStatus::kOk);
  f.rig->drive[1].enter_fault(false);
  EXPECT_EQ(f.backend->enable(), HalStatus::kDeviceFault);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "drives[1]"), nullptr) << f.backend->last_error().detail.c_str();
}

TEST(CanBackendStartup, SdoAbortIsReportedWithObjectAndText) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.rig->drive[3].abort_index = 0x6060;
  EXPECT_EQ(f.backend->configure(), HalStatus::kDeviceFault);
  const std::string t = f.backend->last_error().detail.c_str();
  EXPECT_NE(t.find("drives[3]"), std::string::npos) << t;
  EXPECT_NE(t.find("0x6060:0"), std::string::npos) << t;
  EXPECT_NE(t.find("0x06090030 invalid value for parameter"), std::string::npos) << t;
  EXPECT_EQ(f.backend->sdo_abort_code(), 0x06090030u);
  EXPECT_FALSE(f.backend->configured());
}

TEST(CanBackendStartup, SdoTimeoutAbortsTheTransferAndIsBounded) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.rig->drive[0].answers_sdo = false;
  const std::uint64_t t0 = f.rig->now;
  EXPECT_EQ(f.backend->configure(), HalStatus::kTimeout);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "no reply within 100000 us"), nullptr) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.rig->drive[0].sdo_aborts_received, 1u);  // the client's abort 0x05040000
  EXPECT_EQ(f.backend->sdo_abort_code(), canopen::sdo::kAbortTimeout);
  // Bounded: one SDO timeout (plus a slice), not a hang.
  EXPECT_LE(f.rig->now - t0, f.config.timing.sdo_timeout_us + 2000u);
}

TEST(CanBackendStartup, MissingBootUpTimesOut) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.rig->drive[2].boots = false;
  EXPECT_EQ(f.backend->configure(), HalStatus::kTimeout);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "drives[2] (node 3 on can1): no boot-up"), nullptr) << f.backend->last_error().detail.c_str();
}

TEST(CanBackendStartup, RatedTorqueMismatchIsRefused) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.rig->drive[1].rated_torque_mnm = 700;
  EXPECT_EQ(f.backend->configure(), HalStatus::kInvalidConfig);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "drives[1].rated_torque_mnm: configured 640 mN.m but node 2 reports 700"), nullptr)
      << f.backend->last_error().detail.c_str();
}

TEST(CanBackendStartup, BusLoadAboveThePeriodIsRefused) {
  Fixture f(load("scara_classic_one_bus_refused.json"));
  EXPECT_EQ(f.backend->configure(), HalStatus::kInvalidConfig);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "worst-case cycle 1283.0 us = 128.3 %"), nullptr) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.rig->master[0].frames_sent(), 0u);  // refused before touching the bus
}

TEST(CanBackendStartup, FdConfigOnAClassicTransportIsRefused) {
  CanMasterConfig c = load("scara_fd.json");
  Fixture f(c);
  f.rig->master[0].set_fd_enabled(false);
  EXPECT_EQ(f.backend->configure(), HalStatus::kInvalidConfig);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "does not accept CAN FD"), nullptr) << f.backend->last_error().detail.c_str();
}

TEST(CanBackendStartup, WrongJointCountIsRefused) {
  CanMasterConfig c = load("scara_classic_two_buses.json");
  c.drive_count = 3;
  Fixture f(c);
  EXPECT_EQ(f.backend->configure(), HalStatus::kInvalidConfig);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "4 joints"), nullptr) << f.backend->last_error().detail.c_str();
}

// ---- the cycle ------------------------------------------------------------------------------------------
TEST(CanBackendCycle, ScalesPositionsVelocitiesAndTorques) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  // Joint 0: gear 100, 2^17 increments/rev: a quarter joint turn.
  f.rig->drive[0].position = 131072 * 100 / 4;
  f.rig->drive[0].velocity = 131072 * 100;  // one joint rev/s
  f.rig->drive[1].position = 131072 * 80 / 8;  // direction -1: -pi/4
  f.rig->drive[2].position = 131072 * 5;       // prismatic, lead 20 mm: 0.1 m
  f.rig->drive[3].position = -131072 * 50 / 4;  // -pi/2
  Backend::State s;
  const Backend::Command cmd = torque_all(10.0, 5.0, 50.0, 1.0);
  ASSERT_EQ(f.cycle(s, cmd), HalStatus::kOk);  // the TPDOs answering the enable's last SYNC
  ASSERT_EQ(f.cycle(s, cmd), HalStatus::kOk);  // now with the positions set above
  EXPECT_NEAR(s.q(0), kPi / 2, 1e-12);
  EXPECT_NEAR(s.qd(0), 2 * kPi, 1e-12);
  EXPECT_NEAR(s.q(1), -kPi / 4, 1e-12);
  EXPECT_NEAR(s.q(2), 0.1, 1e-15);
  EXPECT_NEAR(s.q(3), -kPi / 2, 1e-12);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(s.status[j], kJointValid) << j;
  EXPECT_EQ(s.timestamp_us, f.rig->now - f.config.timing.period_us);
  // Torques at the drives (applied at the SYNC that ended write()):
  //   j0 10 N.m / 100 = 0.1 N.m motor / 1.27 N.m rated = 78.74 per mille -> 79
  //   j1 5 N.m, direction -1: -0.0625 / 0.64 = -97.66 -> -98
  //   j2 50 N * 0.02 m / 2 pi = 0.15915 N.m / 0.32 = 497.36 -> 497
  //   j3 1 N.m / 50 / 0.16 = 125
  EXPECT_EQ(f.rig->drive[0].torque_permille, 79);
  EXPECT_EQ(f.rig->drive[1].torque_permille, -98);
  EXPECT_EQ(f.rig->drive[2].torque_permille, 497);
  EXPECT_EQ(f.rig->drive[3].torque_permille, 125);
  EXPECT_EQ(f.backend->can_counters().torque_saturations, 0u);
  EXPECT_EQ(f.backend->can_counters().unknown_ids, 0u);
  EXPECT_EQ(f.backend->can_counters().wrong_length, 0u);
  // Outside position_min = -3.1 rad: the limit bit (the loop faults on it).
  f.rig->drive[3].position = -131072 * 50 / 2;  // -pi
  f.cycle(s, cmd);
  ASSERT_EQ(f.cycle(s, cmd), HalStatus::kOk);
  EXPECT_EQ(s.status[3], kJointValid | kJointLimit);
}

TEST(CanBackendCycle, FramesPerCycleAreRpdosThenSync) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  const std::uint32_t sent0 = f.rig->master[0].frames_sent(), sent1 = f.rig->master[1].frames_sent();
  const std::uint32_t rx0 = f.backend->can_counters().rx_frames;
  for (int k = 0; k < 100; ++k) ASSERT_EQ(f.cycle(s, torque_all(0, 0, 0, 0)), HalStatus::kOk) << k;
  // Per bus and cycle: 2 RPDOs + SYNC out; 2 drives x 2 TPDOs in (+ heartbeats every 100 ms).
  EXPECT_EQ(f.rig->master[0].frames_sent() - sent0, 300u);
  EXPECT_EQ(f.rig->master[1].frames_sent() - sent1, 300u);
  const std::uint32_t rx = f.backend->can_counters().rx_frames - rx0;
  EXPECT_GE(rx, 800u);
  EXPECT_LE(rx, 800u + 4u * 2u);  // at most 2 heartbeats per drive in 100 ms
  EXPECT_EQ(f.rig->drive[0].syncs, f.rig->drive[3].syncs);
}

TEST(CanBackendCycle, NoTorqueUnlessEnabledAndMasked) {
  Fixture f(load("scara_classic_two_buses.json"));
  ASSERT_EQ(f.backend->configure(), HalStatus::kOk);
  Backend::State s;
  f.cycle(s, torque_all(10, 10, 10, 1));
  EXPECT_EQ(f.rig->drive[0].latched_torque, 0);  // not enabled
  ASSERT_EQ(f.backend->enable(), HalStatus::kOk);
  Backend::Command c = torque_all(10, 10, 10, 1);
  c.enable_mask = 0x1;
  f.cycle(s, c);
  EXPECT_EQ(f.rig->drive[0].torque_permille, 79);
  EXPECT_EQ(f.rig->drive[1].latched_torque, 0);
  EXPECT_EQ(f.rig->drive[3].latched_torque, 0);
  f.backend->disable();
  f.cycle(s, torque_all(10, 10, 10, 1));
  EXPECT_EQ(f.rig->drive[0].latched_torque, 0);
  // 0x605A = 0 (the default, written at configure()): disable = quick stop, a stop category 0
  EXPECT_EQ(f.rig->drive[0].quick_stop_option, 0);
  EXPECT_EQ(f.rig->drive[0].latched_cw & 0x87, 0x02);
  EXPECT_EQ(f.rig->drive[0].state, DS::kSwitchOnDisabled);
}

// A ramped quick stop (option code 2) is not a stop category 0: disable() sends shutdown, and
// the quick stop is kept for a latched fault.
TEST(CanBackendCycle, WithARampedQuickStopDisableIsShutdown) {
  CanMasterConfig c = load("scara_classic_two_buses.json");
  c.quick_stop_option_code = 2;
  Fixture f(c);
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(0, 0, 0, 0));
  f.backend->disable();
  f.cycle(s, torque_all(0, 0, 0, 0));
  for (int d = 0; d < 4; ++d) {
    EXPECT_EQ(f.rig->drive[d].quick_stop_option, 2) << d;
    EXPECT_EQ(f.rig->drive[d].latched_cw & 0x87, 0x06) << d;
    EXPECT_EQ(f.rig->drive[d].state, DS::kReadyToSwitchOn) << d;
  }
  c.quick_stop_option_code = 9;
  EXPECT_FALSE(validate(c, c.drive_count).ok());
}

TEST(CanBackendCycle, TorqueLimitAndI16SaturationAreCounted) {
  CanMasterConfig c = load("scara_classic_two_buses.json");
  c.drives[1].torque_limit = 0;  // no joint limit on joint 1: the i16 clamps
  Fixture f(c);
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(100.0, 1e6, 0, 0));  // joint 0 limit 60 N.m
  EXPECT_EQ(f.rig->drive[0].latched_torque, 472);  // 60/100/1.27*1000 = 472.4
  EXPECT_EQ(f.rig->drive[1].latched_torque, -32768);  // direction -1
  EXPECT_EQ(f.backend->can_counters().torque_limited, 1u);
  EXPECT_EQ(f.backend->can_counters().torque_saturations, 1u);
}

TEST(CanBackendCycle, NonFiniteTorqueIsRejectedAndZeroSent) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(10, 0, 0, 0));
  EXPECT_EQ(f.rig->drive[0].latched_torque, 79);
  HalStatus w;
  f.cycle(s, torque_all(std::nan(""), 0, 0, 0), &w);
  EXPECT_EQ(w, HalStatus::kMalformedInput);
  EXPECT_EQ(f.rig->drive[0].latched_torque, 0);
  EXPECT_EQ(f.backend->counters().malformed, 1u);
}

TEST(CanBackendCycle, CanFdOneBusWithSharedRpdo) {
  CanMasterConfig c = load("scara_fd_shared_rpdo.json");
  Fixture f(c);
  f.start();
  for (int d = 0; d < 4; ++d) {
    const FakeDrive& v = f.rig->drive[d];
    EXPECT_EQ(v.rpdo[0].cob, kSharedRpdoCobId) << d;
    ASSERT_EQ(v.rpdo[0].count, d + 2) << d;  // d dummies (u32) then controlword, torque
    for (int e = 0; e < d; ++e) EXPECT_EQ(v.rpdo[0].entries[e], 0x00070020u);
    EXPECT_EQ(v.rpdo[0].entries[d], 0x60400010u);
    ASSERT_EQ(v.tpdo[0].count, 3);  // one 10-byte TPDO
    EXPECT_NE(v.tpdo[1].cob & 0x80000000u, 0u);
  }
  f.rig->drive[3].position = 131072 * 50 / 4;
  Backend::State s;
  const std::uint32_t sent0 = f.rig->master[0].frames_sent();
  f.cycle(s, torque_all(10.0, 5.0, 50.0, 1.0));
  EXPECT_EQ(f.cycle(s, torque_all(10.0, 5.0, 50.0, 1.0)), HalStatus::kOk);
  EXPECT_EQ(f.rig->master[0].frames_sent() - sent0, 4u);  // shared RPDO + SYNC, twice
  EXPECT_NEAR(s.q(3), kPi / 2, 1e-12);
  EXPECT_EQ(f.rig->drive[0].torque_permille, 79);
  EXPECT_EQ(f.rig->drive[1].torque_permille, -98);
  EXPECT_EQ(f.rig->drive[2].torque_permille, 497);
  EXPECT_EQ(f.rig->drive[3].torque_permille, 125);
  EXPECT_EQ(f.backend->can_counters().wrong_length, 0u);
}

TEST(CanBackendCycle, CanFdPerDriveRpdo) {
  Fixture f(load("scara_fd.json"));
  f.start();
  Backend::State s;
  f.rig->drive[2].position = 131072 * 5;
  f.cycle(s, torque_all(0, 0, 50.0, 0));
  EXPECT_EQ(f.cycle(s, torque_all(0, 0, 50.0, 0)), HalStatus::kOk);
  EXPECT_NEAR(s.q(2), 0.1, 1e-15);
  EXPECT_EQ(f.rig->drive[2].torque_permille, 497);
}

TEST(CanBackendCycle, FixedPointScalar) {
  CanMasterConfig c = load("scara_classic_two_buses.json");
  auto rig = std::make_unique<Rig>(c);
  CanBackend<4, fixed::Q<16>, Rig::Transport, Rig::Clock> b(c, rig->tp, 2, rig->clock());
  ASSERT_EQ(b.configure(), HalStatus::kOk) << b.last_error().detail.c_str();
  ASSERT_EQ(b.enable(), HalStatus::kOk) << b.last_error().detail.c_str();
  rig->drive[0].position = 131072 * 100 / 4;
  JointState<fixed::Q<16>, 4> s;
  TorqueCommand<fixed::Q<16>, 4> cmd;
  cmd.torque(0) = fixed::Q<16>(10.0);
  cmd.enable_mask = 0xF;
  for (int k = 0; k < 2; ++k) {
    ASSERT_EQ(b.read(s), HalStatus::kOk);
    b.write(cmd);
    rig->now += 1000;
  }
  EXPECT_EQ(s.q(0).raw(), fixed::Q<16>(kPi / 2).raw());
  EXPECT_EQ(rig->drive[0].torque_permille, 79);
}

// ---- fault paths -----------------------------------------------------------------------------------------
// Every fault: detected within a bounded number of cycles, a code and counter, and on the very
// next write() all drives get zero torque + quick stop, applied by the SYNC that follows.
void expect_reaction(Fixture& f, CanFault code) {
  EXPECT_EQ(f.backend->fault(), code);
  EXPECT_GE(f.backend->can_counters().fault_count(code), 1u);
  EXPECT_FALSE(f.backend->enabled());
  Backend::State s;
  f.cycle(s, torque_all(10, 10, 10, 1));
  for (int d = 0; d < 4; ++d) {
    const FakeDrive& v = f.rig->drive[d];
    if (v.silent || v.state == DS::kFault) continue;
    EXPECT_EQ(v.torque_permille, 0) << d;
    EXPECT_EQ(v.controlword & 0x87, 0x02) << d;  // quick stop applied at the SYNC
  }
}

TEST(CanBackendFaults, DriveStopsSendingTpdos) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  f.rig->drive[2].silent = true;
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);  // TPDOs of the SYNC before the silence
  // max_missed_cycles = 3: two stale cycles (joint 2 kJointStale, the rest fresh), fault on the third.
  for (int k = 0; k < 2; ++k) {
    ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk) << k;
    EXPECT_EQ(s.status[2], kJointValid | kJointStale);
    EXPECT_EQ(s.status[0], kJointValid);
  }
  EXPECT_EQ(f.backend->read(s), HalStatus::kDeviceFault);
  EXPECT_NE(s.status[2] & kJointFault, 0);
  EXPECT_EQ(f.backend->fault_drive(), 2);
  f.backend->write(torque_all(1, 1, 1, 1));
  f.rig->now += 1000;
  expect_reaction(f, CanFault::kTpdoTimeout);
  EXPECT_EQ(f.backend->can_counters().missed_tpdo_cycles, 3u + 1u);
}

TEST(CanBackendFaults, AllDrivesSilentIsATimeoutThenAFault) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(0, 0, 0, 0));
  for (auto& d : f.rig->drive) d.silent = true;
  f.cycle(s, torque_all(0, 0, 0, 0));
  const std::uint32_t counter = s.sample_counter;
  EXPECT_EQ(f.cycle(s, torque_all(0, 0, 0, 0)), HalStatus::kTimeout);
  EXPECT_EQ(s.sample_counter, counter);  // state untouched
  EXPECT_EQ(f.cycle(s, torque_all(0, 0, 0, 0)), HalStatus::kTimeout);
  EXPECT_EQ(f.cycle(s, torque_all(0, 0, 0, 0)), HalStatus::kDeviceFault);
  EXPECT_EQ(f.backend->counters().lost_samples, 2u);
  EXPECT_EQ(f.backend->fault(), CanFault::kTpdoTimeout);
}

TEST(CanBackendFaults, EmcyFaultsInTheSameCycle) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->drive[1].emcy(0x7500);  // communication error, drive still enabled
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  EXPECT_EQ(f.backend->emcy_code(1), 0x7500);
  EXPECT_EQ(f.backend->fault_drive(), 1);
  char text[256];
  f.backend->format_fault(text, sizeof text);
  EXPECT_NE(std::strstr(text, "EMCY 0x7500"), nullptr) << text;
  expect_reaction(f, CanFault::kEmcy);
  EXPECT_EQ(f.backend->counters().faults, 1u);
}

TEST(CanBackendFaults, EmcyErrorResetIsCountedNotAFault) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.rig->drive[1].emcy(0x0000, 0);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  EXPECT_EQ(f.backend->can_counters().emcy_resets, 1u);
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
}

TEST(CanBackendFaults, StatuswordFault) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->drive[3].enter_fault(false);  // no EMCY: only the statusword tells
  f.cycle(s, torque_all(1, 1, 1, 1));  // the SYNC of this write reports it
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  EXPECT_NE(s.status[3] & kJointFault, 0);
  EXPECT_EQ(s.status[0] & kJointFault, 0);
  expect_reaction(f, CanFault::kDriveFault);
}

TEST(CanBackendFaults, DriveLeavingOperationEnabled) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->drive[0].state = DS::kSwitchOnDisabled;  // e.g. its STO input opened
  f.cycle(s, torque_all(1, 1, 1, 1));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  expect_reaction(f, CanFault::kDriveLeftOperation);
}

TEST(CanBackendFaults, HeartbeatLoss) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.rig->drive[2].heartbeat_silent = true;
  // Timeout 350 ms after the last heartbeat (<= 100 ms before the silence): fault after
  // 250..350 cycles + 1.
  int k = 0;
  HalStatus r = HalStatus::kOk;
  for (; k < 400 && r == HalStatus::kOk; ++k) r = f.cycle(s, torque_all(1, 1, 1, 1));
  EXPECT_EQ(r, HalStatus::kDeviceFault);
  EXPECT_GE(k, 250);
  EXPECT_LE(k, 352);
  EXPECT_EQ(f.backend->fault_drive(), 2);
  expect_reaction(f, CanFault::kHeartbeatLost);
}

TEST(CanBackendFaults, DriveRebootSeenInHeartbeat) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  CanFrame boot;
  boot.id = 0x700 + 4;
  boot.len = 1;  // boot-up 0x00
  f.rig->drive[3].send(boot);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  expect_reaction(f, CanFault::kNmtStateLost);
}

// A heartbeat sent before the drive acted on NMT start (still pre-operational) can reach the
// master after the start: seen in a vcan run under TCG, where it faulted the first cycle. It is
// counted and not judged until the drive's first operational heartbeat; after that, the same
// frame is a drive that left operational and faults.
TEST(CanBackendFaults, PreOperationalHeartbeatFromBeforeTheStartIsNotJudged) {
  Fixture f(load("scara_classic_two_buses.json"));
  ASSERT_EQ(f.backend->configure(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  CanFrame preop;
  preop.id = 0x700 + 2;
  preop.len = 1;
  preop.data[0] = 0x7F;
  f.rig->drive[1].send(preop);
  Backend::State s;
  const Backend::Command zero{};
  EXPECT_EQ(f.cycle(s, zero), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.backend->can_counters().stale_heartbeats, 1u);
  // The fake drives beat every 100 ms: 150 periods of 1 ms bring an operational one from each.
  const std::uint32_t beats_before = f.backend->can_counters().heartbeats;
  for (int k = 0; k < 150; ++k) ASSERT_EQ(f.cycle(s, zero), HalStatus::kOk) << k << ": " << f.backend->last_error().detail.c_str();
  ASSERT_GE(f.backend->can_counters().heartbeats, beats_before + 4u);
  f.rig->drive[1].send(preop);
  EXPECT_EQ(f.cycle(s, zero), HalStatus::kDeviceFault);
  EXPECT_EQ(f.backend->fault_drive(), 1);
  EXPECT_EQ(f.backend->can_counters().stale_heartbeats, 1u);
  expect_reaction(f, CanFault::kNmtStateLost);
}

TEST(CanBackendFaults, MalformedAndUnknownFramesAreCountedAndIgnored) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  CanFrame bad_len;  // TPDO1 of node 1 with 3 bytes
  bad_len.id = 0x181;
  bad_len.len = 3;
  CanFrame unknown;
  unknown.id = 0x123;
  unknown.len = 8;
  CanFrame ext;
  ext.id = 0x181;
  ext.flags = kFrameExtended;
  ext.len = 6;
  CanFrame rtr;
  rtr.id = 0x281;
  rtr.flags = kFrameRtr;
  CanFrame bad_emcy;
  bad_emcy.id = 0x81;
  bad_emcy.len = 2;
  CanFrame bad_hb;
  bad_hb.id = 0x701;
  bad_hb.len = 2;
  CanFrame stray_sdo;
  stray_sdo.id = 0x581;
  stray_sdo.len = 8;
  for (const CanFrame& x : {bad_len, unknown, ext, rtr, bad_emcy, bad_hb, stray_sdo}) f.rig->master[0].inject_received(x);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(s.status[j], kJointValid) << j;
  const CanCounters& c = f.backend->can_counters();
  EXPECT_EQ(c.wrong_length, 3u);     // TPDO, EMCY, heartbeat
  EXPECT_EQ(c.unknown_ids, 2u);      // 0x123, extended
  EXPECT_EQ(c.unexpected_frames, 2u);  // RTR, stray SDO reply
  EXPECT_EQ(f.backend->counters().malformed, 3u);
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
}

TEST(CanBackendFaults, WrongLengthInsteadOfTheTpdoMakesTheJointStale) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->drive[0].silent = true;
  f.cycle(s, torque_all(1, 1, 1, 1));
  CanFrame short_tpdo;
  short_tpdo.id = 0x181;
  short_tpdo.len = 5;
  CanFrame vel;
  vel.id = 0x281;
  vel.len = 4;
  f.rig->master[0].inject_received(short_tpdo);
  f.rig->master[0].inject_received(vel);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  EXPECT_EQ(s.status[0], kJointValid | kJointStale);  // half a set is not a sample
}

TEST(CanBackendFaults, BusOffErrorFrame) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->master[1].inject_received(error_frame::make(error_frame::kBusOff));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kBusError);
  EXPECT_EQ(f.backend->fault_interface(), 1);
  EXPECT_EQ(f.backend->can_counters().bus_off, 1u);
  EXPECT_EQ(f.backend->counters().bus_errors, 1u);
  expect_reaction(f, CanFault::kBusOff);
}

TEST(CanBackendFaults, ErrorPassiveErrorFrame) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->master[0].inject_received(error_frame::make(error_frame::kController, error_frame::kCtrlTxPassive));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kBusError);
  EXPECT_EQ(f.backend->can_counters().error_passive, 1u);
  expect_reaction(f, CanFault::kErrorPassive);
}

// on_error_passive = "warn": counted, the cycle goes on with torque; bus-off still faults.
TEST(CanBackendFaults, ErrorPassiveWithTheWarnPolicyIsCountedNotLatched) {
  CanMasterConfig c = load("scara_classic_two_buses.json");
  c.on_error_passive = ErrorPassivePolicy::kWarn;
  Fixture f(c);
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->master[0].inject_received(error_frame::make(error_frame::kController, error_frame::kCtrlTxPassive));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  EXPECT_EQ(f.backend->can_counters().error_passive, 1u);
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
  EXPECT_TRUE(f.backend->enabled());
  for (int d = 0; d < 4; ++d) EXPECT_NE(f.rig->drive[d].torque_permille, 0) << d;  // torque still applied
  EXPECT_TRUE(f.backend->error_passive_now(0));
  EXPECT_FALSE(f.backend->error_passive_now(1));
  f.rig->master[0].inject_received(error_frame::make(error_frame::kController, error_frame::kCtrlActive));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  EXPECT_FALSE(f.backend->error_passive_now(0));
  EXPECT_EQ(f.backend->can_counters().error_active_recoveries, 1u);
  f.rig->master[0].inject_received(error_frame::make(error_frame::kBusOff));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kBusError);
  expect_reaction(f, CanFault::kBusOff);
}

TEST(CanBackendFaults, OtherErrorFramesAreCounted) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.rig->master[0].inject_received(error_frame::make(error_frame::kController, error_frame::kCtrlRxOverflow));
  f.rig->master[0].inject_received(error_frame::make(error_frame::kNoAck));
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  EXPECT_EQ(f.backend->can_counters().error_frames, 2u);
  EXPECT_EQ(f.backend->can_counters().controller_rx_overflow, 1u);
}

TEST(CanBackendFaults, NoBuffersOnSend) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  HalStatus w;
  f.cycle(s, torque_all(1, 1, 1, 1));
  // One cycle whose frames do not go out (ENOBUFS): counted, tolerated.
  f.rig->master[0].fail_next_sends(1, CanIoStatus::kNoBuffers);
  f.cycle(s, torque_all(1, 1, 1, 1), &w);
  EXPECT_EQ(w, HalStatus::kOk);
  EXPECT_EQ(f.backend->can_counters().tx_no_buffers, 1u);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1), &w), HalStatus::kOk);  // bus 0 drives: stale (no SYNC)
  EXPECT_EQ(s.status[0], kJointValid | kJointStale);
  EXPECT_EQ(s.status[2], kJointValid);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1), &w), HalStatus::kOk);
  EXPECT_EQ(s.status[0], kJointValid);
  // max_tx_failure_cycles = 2 consecutive: a fault, write() says kBusError.
  f.rig->master[0].fail_next_sends(2, CanIoStatus::kNoBuffers);
  f.cycle(s, torque_all(1, 1, 1, 1), &w);
  EXPECT_EQ(w, HalStatus::kOk);
  f.cycle(s, torque_all(1, 1, 1, 1), &w);
  EXPECT_EQ(w, HalStatus::kBusError);
  EXPECT_EQ(f.backend->fault(), CanFault::kTxFailure);
  EXPECT_EQ(f.backend->fault_interface(), 0);
  EXPECT_EQ(f.backend->can_counters().tx_failures, 3u);
  // Reaction on the bus that still works.
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kBusError);
  EXPECT_EQ(f.rig->drive[2].controlword & 0x87, 0x02);
  EXPECT_EQ(f.rig->drive[2].torque_permille, 0);
}

// ---- timing.cycle = sync_before_read ------------------------------------------------------------
CanMasterConfig sync_before_read(const char* file, std::uint32_t tpdo_wait_us) {
  CanMasterConfig c = load(file);
  c.timing.cycle = CanCycle::kSyncBeforeRead;
  c.timing.tpdo_wait_us = tpdo_wait_us;
  return c;
}

// Two classic buses, 2 drives each: SYNC 55 + 4 TPDOs (115 + 95 us each pair) 420 + EMCY 135 =
// 610 us from SYNC to the last TPDO; the window is 700 us.
TEST(CanBackendSyncBeforeRead, SampleAtThisCyclesSyncAndRpdosActOnReception) {
  Fixture f(sync_before_read("scara_classic_two_buses.json", 700));
  f.start();
  for (int d = 0; d < 4; ++d) EXPECT_EQ(f.rig->drive[d].rpdo[0].transmission, 255) << d;  // event-driven
  Backend::State s;
  const Backend::Command cmd = torque_all(10.0, 5.0, 50.0, 1.0);
  f.rig->drive[0].position = 131072 * 100 / 4;  // a quarter joint turn
  const std::uint32_t sent0 = f.rig->master[0].frames_sent();
  const std::uint32_t syncs0 = f.rig->drive[0].syncs;
  const std::uint64_t t0 = f.rig->now;
  ASSERT_EQ(f.backend->read(s), HalStatus::kOk);
  // The SYNC went out in read() and the sample is the one taken at it (not the previous SYNC's).
  EXPECT_EQ(f.rig->master[0].frames_sent() - sent0, 1u);
  EXPECT_EQ(f.rig->drive[0].syncs - syncs0, 1u);
  EXPECT_NEAR(s.q(0), kPi / 2, 1e-12);
  EXPECT_EQ(s.timestamp_us, t0);
  EXPECT_EQ(f.rig->now, t0);  // every TPDO was there: no waiting
  // write(): RPDOs only, applied on reception (ScalesPositionsVelocitiesAndTorques' figures).
  ASSERT_EQ(f.backend->write(cmd), HalStatus::kOk);
  EXPECT_EQ(f.rig->master[0].frames_sent() - sent0, 3u);  // + 2 RPDOs, no SYNC
  EXPECT_EQ(f.rig->drive[0].syncs - syncs0, 1u);
  EXPECT_EQ(f.rig->drive[0].torque_permille, 79);
  EXPECT_EQ(f.rig->drive[1].torque_permille, -98);
  EXPECT_EQ(f.rig->drive[2].torque_permille, 497);
  EXPECT_EQ(f.rig->drive[3].torque_permille, 125);
  // 100 cycles: per bus 2 RPDOs + 1 SYNC each, every sample complete.
  const std::uint32_t sent1 = f.rig->master[1].frames_sent();
  for (int k = 0; k < 100; ++k) ASSERT_EQ(f.cycle(s, cmd), HalStatus::kOk) << k;
  EXPECT_EQ(f.rig->master[1].frames_sent() - sent1, 300u);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(s.status[j], kJointValid) << j;
  EXPECT_EQ(f.backend->can_counters().missed_tpdo_cycles, 0u);
}

// A silent drive: read() waits exactly tpdo_wait_us (the manual clock advances only by what the
// master asks to wait), reports the joint stale, and after max_missed_cycles = 3 latches the
// timeout; the reaction (quick stop, zero torque) reaches the others on reception.
TEST(CanBackendSyncBeforeRead, SilentDriveWaitIsBoundedThenFaults) {
  Fixture f(sync_before_read("scara_classic_two_buses.json", 700));
  f.start();
  Backend::State s;
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  f.rig->drive[2].silent = true;
  for (int k = 0; k < 2; ++k) {
    const std::uint64_t t0 = f.rig->now;
    ASSERT_EQ(f.backend->read(s), HalStatus::kOk) << k;
    EXPECT_EQ(f.rig->now - t0, 700u) << k;
    EXPECT_EQ(s.status[2], kJointValid | kJointStale);
    EXPECT_EQ(s.status[0], kJointValid);
    f.backend->write(torque_all(1, 1, 1, 1));
    f.rig->now += 300;  // the rest of the period
  }
  EXPECT_EQ(f.backend->read(s), HalStatus::kDeviceFault);
  EXPECT_EQ(f.backend->fault(), CanFault::kTpdoTimeout);
  EXPECT_EQ(f.backend->fault_drive(), 2);
  f.backend->write(torque_all(1, 1, 1, 1));
  for (int d = 0; d < 4; ++d) {
    if (d == 2) continue;
    EXPECT_EQ(f.rig->drive[d].torque_permille, 0) << d;  // before any further SYNC
    EXPECT_EQ(f.rig->drive[d].controlword & 0x87, 0x02) << d;
  }
}

// With the SYNC in read() and the RPDOs in write(), a cycle sends twice per bus; a cycle with
// either send short counts once, and max_tx_failure_cycles = 2 means two such CYCLES.
TEST(CanBackendSyncBeforeRead, ShortSendsCountPerCycle) {
  Fixture f(sync_before_read("scara_classic_two_buses.json", 700));
  f.start();
  Backend::State s;
  HalStatus w;
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  f.rig->master[0].fail_next_sends(2, CanIoStatus::kNoBuffers);  // this cycle's SYNC and RPDOs
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1), &w), HalStatus::kOk);
  EXPECT_EQ(s.status[0], kJointValid | kJointStale);  // no SYNC on bus 0: no TPDOs
  EXPECT_EQ(s.status[2], kJointValid);
  EXPECT_EQ(w, HalStatus::kOk);
  EXPECT_EQ(f.backend->can_counters().tx_failures, 1u);
  EXPECT_EQ(f.backend->can_counters().tx_no_buffers, 1u);
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1), &w), HalStatus::kOk);
  EXPECT_EQ(s.status[0], kJointValid);
  f.rig->master[0].fail_next_sends(3, CanIoStatus::kNoBuffers);  // cycle 1 both, cycle 2 the SYNC
  f.cycle(s, torque_all(1, 1, 1, 1), &w);
  EXPECT_EQ(w, HalStatus::kOk);
  f.cycle(s, torque_all(1, 1, 1, 1), &w);
  EXPECT_EQ(w, HalStatus::kBusError);
  EXPECT_EQ(f.backend->fault(), CanFault::kTxFailure);
  EXPECT_EQ(f.backend->can_counters().tx_failures, 3u);
}

TEST(CanBackendFaults, ResetFaultClearsAfterTheCauseAndNeverReenables) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->drive[1].enter_fault(true);
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  EXPECT_EQ(f.backend->enable(), HalStatus::kDeviceFault);  // latched
  // Cause persists: refused, with the drive named.
  f.rig->drive[1].fault_persists = true;
  EXPECT_EQ(f.backend->reset_fault(), HalStatus::kDeviceFault);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "drives[1]"), nullptr) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.backend->fault(), CanFault::kEmcy);
  // Cause gone: the rising edge of bit 7 resets the drive; the backend is not re-enabled.
  f.rig->drive[1].fault_persists = false;
  EXPECT_EQ(f.backend->reset_fault(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
  // Out of fault, power stage off: the disable() after the reset is the quick stop (0x605A = 0)
  EXPECT_EQ(f.rig->drive[1].state, DS::kSwitchOnDisabled);
  EXPECT_FALSE(f.backend->enabled());
  ASSERT_EQ(f.backend->enable(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.cycle(s, torque_all(10, 1, 1, 1)), HalStatus::kOk);
  EXPECT_EQ(f.rig->drive[0].torque_permille, 79);
}

// Found by fuzz_can_backend_rx: when bus 0's send latched kTxFailure inside write(), bus 1's
// frames of the same write() had been built before it and still carried torque.
TEST(CanBackendFaults, TxFailureOnOneBusZeroesTheOtherInTheSameWrite) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  ASSERT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kOk);
  ASSERT_NE(f.rig->drive[3].torque_permille, 0);
  f.rig->master[0].fail_next_sends(100, CanIoStatus::kNoBuffers);  // bus 0 sends nothing from now on
  for (int k = 0; k < 5 && f.backend->fault() == CanFault::kNone; ++k) {
    f.backend->read(s);
    f.backend->write(torque_all(1, 1, 1, 1));  // the write whose bus-0 send latches the fault
    f.rig->now += f.config.timing.period_us;
  }
  ASSERT_EQ(f.backend->fault(), CanFault::kTxFailure);
  f.rig->pump();  // bus 1's drives act on that write's SYNC
  for (int d = 2; d < 4; ++d) {
    EXPECT_EQ(f.rig->drive[d].torque_permille, 0) << d;
    EXPECT_EQ(f.rig->drive[d].controlword & 0x87, 0x02) << d;  // quick stop
  }
}

// Found by fuzz_can_backend_rx: a failed reset_fault() left controlword shutdown while the
// fault stayed latched; the documented reaction is quick stop on every write() until cleared.
TEST(CanBackendFaults, FailedResetFaultKeepsQuickStop) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.cycle(s, torque_all(1, 1, 1, 1));
  f.rig->drive[1].enter_fault(true);
  f.rig->drive[1].fault_persists = true;
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  ASSERT_EQ(f.backend->reset_fault(), HalStatus::kDeviceFault);
  ASSERT_EQ(f.backend->fault(), CanFault::kEmcy);
  const std::uint32_t before = f.rig->drive[0].quick_stops_seen;
  EXPECT_EQ(f.cycle(s, torque_all(1, 1, 1, 1)), HalStatus::kDeviceFault);
  for (int d = 0; d < 4; ++d) {
    EXPECT_EQ(f.backend->controlword(d), cia402::kCwQuickStop) << d;
    EXPECT_EQ(f.rig->drive[d].torque_permille, 0) << d;
  }
  EXPECT_EQ(f.rig->drive[0].quick_stops_seen, before + 1);  // the drive applied it at the SYNC
}

// Found by fuzz_can_backend_rx: a bus-off reported during configure() stayed latched while the
// start-up's counter reset erased its count; the start-up now fails with it, counted.
TEST(CanBackendStartup, BusOffDuringStartupFailsConfigure) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.rig->next_received = error_frame::make(error_frame::kBusOff);
  f.rig->has_next_received = true;
  EXPECT_EQ(f.backend->configure(), HalStatus::kBusError);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "bus-off"), nullptr) << f.backend->last_error().detail.c_str();
  EXPECT_FALSE(f.backend->configured());
  EXPECT_EQ(f.backend->fault(), CanFault::kBusOff);
  EXPECT_EQ(f.backend->counters().faults, 1u);
  EXPECT_EQ(f.backend->can_counters().fault_count(CanFault::kBusOff), 1u);
  // The cause gone, configure() again starts clean.
  EXPECT_EQ(f.backend->configure(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
}

TEST(CanBackendFaults, ResetFaultAfterTpdoLossNeedsTheDriveBack) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  f.rig->drive[0].silent = true;
  for (int k = 0; k < 5; ++k) f.cycle(s, torque_all(0, 0, 0, 0));
  EXPECT_EQ(f.backend->fault(), CanFault::kTpdoTimeout);
  EXPECT_EQ(f.backend->reset_fault(), HalStatus::kDeviceFault);
  EXPECT_NE(std::strstr(f.backend->last_error().detail.c_str(), "sends no TPDOs"), nullptr) << f.backend->last_error().detail.c_str();
  f.rig->drive[0].silent = false;
  EXPECT_EQ(f.backend->reset_fault(), HalStatus::kOk) << f.backend->last_error().detail.c_str();
}

TEST(CanBackendCycle, AllocationFreeCycleWithFaultsAndResets) {
  Fixture f(load("scara_classic_two_buses.json"));
  f.start();
  Backend::State s;
  g_allocations = 0;
  g_counting = true;
  int faults = 0;
  for (int k = 0; k < 1000; ++k) {
    if (k % 200 == 50) f.rig->drive[k / 200 % 4].emcy(0x5000);
    if (k % 200 == 120) f.rig->master[0].inject_received(error_frame::make(error_frame::kBusOff));
    if (k % 200 == 160) f.rig->master[1].fail_next_sends(3, CanIoStatus::kNoBuffers);
    const HalStatus r = f.cycle(s, torque_all(1, 2, 3, 0.5));
    if (r != HalStatus::kOk && f.backend->fault() != CanFault::kNone) {
      ++faults;
      f.backend->disable();
      f.backend->reset_fault();
      f.backend->enable();
    }
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_GE(faults, 15);  // 5 x (EMCY, bus-off, ENOBUFS)
  EXPECT_EQ(f.backend->fault(), CanFault::kNone);
}

// ---- through the firmware's ControlLoop -----------------------------------------------------------------
// The loop drives the CAN master like any backend: enable inside a cycle, the controller's
// torque reaches the drives, and a drive's EMCY becomes the loop's kDeviceFault with zero torque.
TEST(CanBackendLoop, ControlLoopRunsAndFaultsOverCan) {
  using Ctl = control::JointController<model::Scara<double>>;
  using Loop = fw::ControlLoop<Backend, Ctl, 16>;
  Fixture f(load("scara_classic_two_buses.json"));
  const model::Scara<double> scara;
  Ctl ctl(scara);
  Ctl::Config cc;
  cc.gains.kp = Vec<double, 4>::Constant(2.0);
  cc.gains.kv = Vec<double, 4>::Constant(1.5);
  cc.observer.y = observer::scalar_gain<4>(95.8);
  cc.observer.period_s = 1e-3;
  auto loop = std::make_unique<Loop>(*f.backend, ctl);
  ASSERT_EQ(loop->configure({}, cc), fw::LoopError::kNone) << f.backend->last_error().detail.c_str();
  control::Reference<double, 4> ref;
  f.rig->now += 1000;
  EXPECT_EQ(loop->cycle(ref).state, fw::LoopState::kWaitingForEnable);
  ASSERT_EQ(loop->request_enable(), fw::LoopError::kNone);
  for (int k = 0; k < 20; ++k) {
    f.rig->now += 1000;
    const auto r = loop->cycle(ref);
    ASSERT_EQ(r.state, fw::LoopState::kRunning) << k << ": " << fw::to_string(r.error);
    EXPECT_FALSE(r.held) << k;
  }
  // The quill (joint 2, vertical) needs a holding force: it reached drive 2 as target torque.
  EXPECT_NE(f.rig->drive[2].torque_permille, 0);
  f.rig->drive[1].emcy(0x3210);  // DC link over-voltage
  f.rig->now += 1000;
  const auto r = loop->cycle(ref);
  EXPECT_EQ(r.state, fw::LoopState::kFault);
  EXPECT_EQ(loop->last_error(), fw::LoopError::kDeviceFault);
  f.rig->now += 1000;
  loop->cycle(ref);
  for (int d = 0; d < 4; ++d) EXPECT_EQ(f.rig->drive[d].torque_permille, 0) << d;
  EXPECT_EQ(f.backend->fault(), CanFault::kEmcy);
}

}  // namespace
}  // namespace nldo::hal::can
