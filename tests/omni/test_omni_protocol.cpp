// The PHANToM Omni backend (nldo_hal/omni/) through every protocol step and fault path, against
// the simulated device (nldo_sim/omni/simulated_omni.hpp), plus the real libraw1394 transport
// (linked for real: this machine has no FireWire, so it must fail with a defined code) and the
// calibration file.
#include <gtest/gtest.h>

#include <glob.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "nldo_hal/hal.hpp"
#include "nldo_hal/omni/omni_backend.hpp"
#include "nldo_hal/omni/omni_calibration_file.hpp"
#include "nldo_hal/omni/omni_protocol.hpp"
#include "nldo_hal/omni/raw1394_transport.hpp"
#include "nldo_sim/omni/simulated_omni.hpp"

#include "support/counting_operator_new.hpp"  // this executable's operator new counts

namespace nldo::test {
namespace {

namespace po = hal::omni;
using hal::HalStatus;
using po::OmniBackend;
using po::OmniError;
using po::OmniFault;
using sim::omni::SimOmniConfig;
using sim::omni::SimOmniFault;
using sim::omni::SimOmniInjection;
using sim::omni::SimOmniLogEntry;
using sim::omni::SimOmniTransport;

constexpr double kRadPerCount = kTwoPi / 15000.0;  // 4.19e-4 rad

// A plant the test moves by hand; it records the torque the device applies.
template <int N>
struct ScriptedPlant {
  static constexpr int kDof = N;
  struct State {
    Vec<double, N> q = Vec<double, N>::Zero();
    Vec<double, N> qd = Vec<double, N>::Zero();
  } s;
  Vec<double, N> last_torque = Vec<double, N>::Zero();
  int advances = 0;
  const State& state() const { return s; }
  void advance(const Vec<double, N>& tau, double) {
    last_torque = tau;
    ++advances;
  }
};

template <int N>
using Transport = SimOmniTransport<ScriptedPlant<N>>;
template <int N>
using Backend = OmniBackend<Transport<N>, double, N>;

static_assert(hal::check_backend<Backend<3>>());
static_assert(hal::check_backend<Backend<2>>());
static_assert(hal::check_backend<OmniBackend<po::Raw1394Transport, float, 2>>());
static_assert(po::check_omni_transport<Transport<3>>());

po::OmniCalibration calibration_for(const SimOmniConfig& d) {
  po::OmniCalibration c;
  c.torque_calibrated = true;
  for (int m = 0; m < 3; ++m) c.motor[m] = {d.nm_per_count[m], d.sign[m]};
  for (int j = 0; j < 3; ++j) c.home_angle_rad[j] = d.home_angle_rad[j];
  return c;
}

template <int N>
struct Rig {
  explicit Rig(SimOmniConfig dc = {}, po::OmniBackendConfig bc = {}, bool calibrated = true)
      : device(dc), transport(plant, dc), backend(transport, bc, make_cal(dc, calibrated)) {}
  static po::OmniCalibration make_cal(const SimOmniConfig& dc, bool calibrated) {
    po::OmniCalibration c = calibration_for(dc);
    c.torque_calibrated = calibrated;
    return c;
  }
  HalStatus read() { return backend.read(state); }
  HalStatus write(const Vec<double, N>& tau, std::uint32_t mask = hal::all_joints_mask<N>()) {
    hal::TorqueCommand<double, N> cmd;
    cmd.torque = tau;
    cmd.enable_mask = mask;
    return backend.write(cmd);
  }
  std::size_t log_size() const { return transport.log_entries().size(); }

  SimOmniConfig device;
  ScriptedPlant<N> plant;
  Transport<N> transport;
  Backend<N> backend;
  hal::JointState<double, N> state;
};

bool is_safe_packet(const SimOmniLogEntry& e) {
  if (e.kind != SimOmniLogEntry::kTransmit || e.len != 16) return false;
  po::TxPacket p;
  if (!po::decode_tx(e.bytes, e.len, p)) return false;
  return p.dac[0] == po::kDacZero && p.dac[1] == po::kDacZero && p.dac[2] == po::kDacZero && !p.motors_on();
}

// The first host action logged at or after `from` is the safe packet (DAC 0x7FF, motors off).
void expect_safe_first(const std::vector<SimOmniLogEntry>& log, std::size_t from) {
  ASSERT_LT(from, log.size()) << "nothing was sent after the fault";
  EXPECT_TRUE(is_safe_packet(log[from])) << "first action after the fault is kind " << int(log[from].kind);
}

// ---------------------------------------------------------------------------------------------
// Packet layouts.

TEST(OmniProtocol, RxPacketOffsetsAndLittleEndian) {
  std::uint8_t b[44] = {};
  b[4] = 0x34; b[5] = 0x12;   // encoder 1 = 0x1234
  b[6] = 0xFE; b[7] = 0xFF;   // encoder 2 = -2
  b[8] = 0x00; b[9] = 0x80;   // encoder 3 = -32768
  b[10] = 0x00; b[11] = 0x80; // pot A1
  b[22] = 0xFF; b[23] = 0x7F; // pot B1
  b[18] = 0x2A;               // packet number
  b[19] = 0x02;               // button 1 pressed (bit0 = 0), button 2 released, docked (bit2 = 0)
  b[32] = 0x04; b[33] = 0x03; b[34] = 0x02; b[35] = 0x01;  // counter
  b[40] = 0x07;
  po::RxPacket p;
  ASSERT_TRUE(po::decode_rx(b, 44, p));
  EXPECT_EQ(p.encoder[0], 0x1234);
  EXPECT_EQ(p.encoder[1], -2);
  EXPECT_EQ(p.encoder[2], -32768);
  EXPECT_EQ(p.pot_a[0], 0x8000);
  EXPECT_EQ(p.pot_b[0], 0x7FFF);
  EXPECT_EQ(p.packet_number, 0x2A);
  EXPECT_TRUE(p.button1_pressed());
  EXPECT_FALSE(p.button2_pressed());
  EXPECT_TRUE(p.docked());
  EXPECT_EQ(p.counter, 0x01020304u);
  EXPECT_EQ(p.slow_counter, 7u);
  std::uint8_t again[44];
  po::encode_rx(p, again);
  EXPECT_EQ(0, std::memcmp(b, again, 44));
  EXPECT_FALSE(po::decode_rx(b, 43, p));
  EXPECT_FALSE(po::decode_rx(b, 45, p));
}

TEST(OmniProtocol, TxPacketLayoutAndValidation) {
  po::TxPacket p;
  p.dac[0] = 0x7FF;
  p.dac[1] = 0x000;
  p.dac[2] = 0xFFE;
  p.control = po::control_word(true, po::DockLed::kSolid);
  EXPECT_EQ(p.control, 0x53C0 | 0x8 | 0x3);
  std::uint8_t b[16];
  po::encode_tx(p, b);
  const std::uint8_t expected[16] = {0xFF, 0x07, 0x00, 0x00, 0xFE, 0x0F, 0xCB, 0x53, 0, 0, 0, 0, 0, 0, 0, 0};
  EXPECT_EQ(0, std::memcmp(b, expected, 16));
  po::TxPacket back;
  EXPECT_TRUE(po::decode_tx(b, 16, back));
  b[12] = 1;  // a must-be-zero word
  EXPECT_FALSE(po::decode_tx(b, 16, back));
  b[12] = 0;
  b[4] = 0xFF;  // DAC 3 = 0xFFF > 0xFFE
  EXPECT_FALSE(po::decode_tx(b, 16, back));
  EXPECT_EQ(po::control_word(false, po::DockLed::kOff), 0x53C0);
  EXPECT_EQ(po::control_word(false, po::DockLed::kFlash), 0x53C1);
  EXPECT_EQ(po::control_word(false, po::DockLed::kFastFlash), 0x53C2);
}

TEST(OmniProtocol, SerialNumberDecoding) {
  // a=1, b=02, c=34? c is 5 bits (<= 31): use c = 31; d = 5, e = 00678.
  const std::uint32_t reg = po::encode_serial(1, 2, 31, 5, 678);
  EXPECT_EQ(reg & 0x80000001u, 0x80000001u);
  const po::SerialNumber s = po::decode_serial(reg);
  ASSERT_TRUE(s.valid);
  EXPECT_STREQ(s.digits, "10231500678");
  // Hand-packed: a=7 (25..23), b=15 (22..19), c=0, d=0, e=1023 (10..1).
  const po::SerialNumber m = po::decode_serial(0x80000001u | (7u << 23) | (15u << 19) | (1023u << 1));
  ASSERT_TRUE(m.valid);
  EXPECT_STREQ(m.digits, "71500001023");
  EXPECT_FALSE(po::decode_serial(0x00000001u).valid);  // bit31 clear
  EXPECT_FALSE(po::decode_serial(0x80000000u).valid);  // bit0 clear
  EXPECT_EQ(po::encode_serial(8, 0, 0, 0, 0), 0u);     // field out of range
}

// ---------------------------------------------------------------------------------------------
// The real libraw1394, linked into this binary.

bool machine_has_firewire() {
  glob_t g{};
  const bool any = glob("/dev/fw*", 0, nullptr, &g) == 0 && g.gl_pathc > 0;
  globfree(&g);
  return any;
}

TEST(OmniRaw1394, RealHandleWithoutFireWireFailsWithDefinedCode) {
  if (machine_has_firewire()) GTEST_SKIP() << "this machine has /dev/fw*: the no-hardware path is not testable";
  po::Raw1394Transport t;
  const po::OmniIo io = t.open(0);
  // libraw1394 2.x creates the handle (juju) and finds zero ports; with no stack at all the
  // handle creation itself fails. Both are defined codes; which one depends on the kernel.
  EXPECT_TRUE(io == po::OmniIo::kNoPort || io == po::OmniIo::kNoHandle) << po::to_string(io);
  EXPECT_FALSE(t.is_open());
  EXPECT_EQ(t.node_count(), 0);
  std::uint32_t v = 0;
  EXPECT_EQ(t.read_quadlet(0xFFC1, po::kIdRegister, v), po::OmniIo::kNotOpen);
  std::size_t len = 0;
  std::uint8_t buf[64];
  EXPECT_EQ(t.receive(buf, sizeof buf, len, 0), po::OmniIo::kNotOpen);
  EXPECT_EQ(t.transmit(buf, 16), po::OmniIo::kNotOpen);
  EXPECT_EQ(t.open(-1), po::OmniIo::kBadArgument);

  // The backend over the real transport: configure fails as a bus error with the reason kept.
  OmniBackend<po::Raw1394Transport, double, 3> b(t, {}, po::OmniCalibration{});
  EXPECT_EQ(b.configure(), HalStatus::kBusError);
  EXPECT_EQ(b.last_error(), OmniError::kTransport);
  EXPECT_TRUE(b.last_io() == po::OmniIo::kNoPort || b.last_io() == po::OmniIo::kNoHandle);
  hal::JointState<double, 3> s;
  EXPECT_EQ(b.read(s), HalStatus::kNotConfigured);
  EXPECT_EQ(b.write({}), HalStatus::kNotConfigured);
  EXPECT_EQ(b.enable(), HalStatus::kNotConfigured);
  EXPECT_EQ(b.disable(), HalStatus::kOk);  // callable in any state
}

// ---------------------------------------------------------------------------------------------
// Discovery and the start sequence.

TEST(OmniStart, DiscoverySerialChannelsAndStartSequenceInOrder) {
  Rig<3> r;
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  EXPECT_EQ(r.backend.node(), 0xFFC1);
  ASSERT_TRUE(r.backend.serial().valid);
  EXPECT_STREQ(r.backend.serial().digits, "10231500678");
  const auto& log = r.transport.log_entries();
  // Expected: open, ROM vendor of node 1 (the host, node 0, is skipped), ID register, serial,
  // two channel allocations, 0x1000 = tx, 0x1001 = rx, 0x20010, 0x1087 = 0x08, iso start, safe packet.
  ASSERT_GE(log.size(), 12u);
  std::size_t i = 0;
  EXPECT_EQ(log[i++].kind, SimOmniLogEntry::kOpen);
  EXPECT_EQ(log[i].kind, SimOmniLogEntry::kRead);
  EXPECT_EQ(log[i++].addr, po::kConfigRomVendorQuadlet);
  EXPECT_EQ(log[i++].addr, po::kIdRegister);
  EXPECT_EQ(log[i++].addr, po::kSerialRegister);
  EXPECT_EQ(log[i].kind, SimOmniLogEntry::kAllocate);
  const int tx = static_cast<int>(log[i++].addr);
  EXPECT_EQ(log[i].kind, SimOmniLogEntry::kAllocate);
  const int rx = static_cast<int>(log[i++].addr);
  EXPECT_NE(tx, rx);
  EXPECT_EQ(r.backend.tx_channel(), tx);
  EXPECT_EQ(r.backend.rx_channel(), rx);
  EXPECT_EQ(log[i].kind, SimOmniLogEntry::kWrite);
  EXPECT_EQ(log[i].addr, po::kHostTxChannelRegister);
  EXPECT_EQ(log[i].len, 1u);
  EXPECT_EQ(log[i++].bytes[0], tx);
  EXPECT_EQ(log[i].addr, po::kOmniTxChannelRegister);
  EXPECT_EQ(log[i++].bytes[0], rx);
  EXPECT_EQ(log[i].addr, po::kRegister20010);
  EXPECT_EQ(log[i].len, 4u);
  EXPECT_EQ(0, std::memcmp(log[i++].bytes, po::kRegister20010Bytes, 4));
  EXPECT_EQ(log[i].addr, po::kStreamRegister);
  EXPECT_EQ(log[i++].bytes[0], 0x08);
  EXPECT_EQ(log[i].kind, SimOmniLogEntry::kIsoStart);
  EXPECT_EQ(log[i].bytes[0], rx);
  EXPECT_EQ(log[i++].bytes[1], tx);
  EXPECT_TRUE(is_safe_packet(log[i++]));
  EXPECT_TRUE(r.transport.streaming());
  EXPECT_TRUE(r.transport.reg_20010_written());
  EXPECT_EQ(r.backend.counters().reads, 0u);

  // Shutdown: the safe packet, then streaming off, iso stop, channels freed.
  const std::size_t before = r.log_size();
  r.backend.shutdown();
  ASSERT_GE(r.log_size(), before + 5);
  EXPECT_TRUE(is_safe_packet(log[before]));
  EXPECT_EQ(log[before + 1].addr, po::kStreamRegister);
  EXPECT_EQ(log[before + 1].bytes[0], 0x00);
  EXPECT_EQ(log[before + 2].kind, SimOmniLogEntry::kIsoStop);
  EXPECT_FALSE(r.transport.streaming());
}

TEST(OmniStart, Register20010IsAConfigurationChoice) {
  po::OmniBackendConfig bc;
  bc.write_register_20010 = false;
  Rig<3> r({}, bc);
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  for (const auto& e : r.transport.log_entries()) EXPECT_NE(e.addr, po::kRegister20010);
  EXPECT_FALSE(r.transport.reg_20010_written());
}

TEST(OmniStart, RefusesWrongDeviceSerialAndMissingChannels) {
  {
    SimOmniConfig d;
    d.company_id = 0x001122;  // some other vendor's node
    Rig<3> r(d);
    EXPECT_EQ(r.backend.configure(), HalStatus::kDeviceFault);
    EXPECT_EQ(r.backend.last_error(), OmniError::kNoOmni);
  }
  {
    SimOmniConfig d;
    d.id_register = 0x12345678;  // SensAble OUI but not an Omni
    Rig<3> r(d);
    EXPECT_EQ(r.backend.configure(), HalStatus::kDeviceFault);
    EXPECT_EQ(r.backend.last_error(), OmniError::kNoOmni);
  }
  {
    SimOmniConfig d;
    d.channels_available = 1u;  // one free channel, two needed
    Rig<3> r(d);
    EXPECT_EQ(r.backend.configure(), HalStatus::kBusError);
    EXPECT_EQ(r.backend.last_io(), po::OmniIo::kNoChannel);
  }
  {
    SimOmniConfig d;
    ScriptedPlant<3> plant;
    Transport<3> t(plant, d);
    po::OmniCalibration c = calibration_for(d);
    std::memcpy(c.serial, "99999999999", 12);
    Backend<3> b(t, {}, c);
    EXPECT_EQ(b.configure(), HalStatus::kInvalidConfig);
    EXPECT_EQ(b.last_error(), OmniError::kSerialMismatch);
    std::memcpy(c.serial, "10231500678", 12);
    Backend<3> ok(t, {}, c);
    EXPECT_EQ(ok.configure(), HalStatus::kOk);
  }
  {
    po::OmniBackendConfig bc;
    bc.velocity_window = 0;
    Rig<3> r({}, bc);
    EXPECT_EQ(r.backend.configure(), HalStatus::kInvalidConfig);
    EXPECT_EQ(r.backend.last_error(), OmniError::kBadConfig);
  }
}

// ---------------------------------------------------------------------------------------------
// Receive: encoders to joint angles, homing, inputs.

TEST(OmniRx, KinematicsHomingAndInputs) {
  SimOmniConfig d;
  d.home_angle_rad[1] = 0.23;  // a home pose off zero (one driver's offsets)
  d.home_angle_rad[2] = -0.37;
  po::OmniBackendConfig bc;
  bc.max_counts_per_packet = 5000;  // the test jumps 0.43 rad in one packet
  Rig<3> r(d, bc);
  r.plant.s.q << 0.0, 0.23, -0.37;  // docked at the home pose
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  EXPECT_FALSE(r.backend.homed());
  ASSERT_EQ(r.read(), HalStatus::kOk);  // packet 0: docked -> homed
  EXPECT_TRUE(r.backend.homed());
  EXPECT_TRUE(r.backend.inputs().docked);
  for (int j = 0; j < 3; ++j) EXPECT_EQ(r.state.q(j), d.home_angle_rad[j]) << j;  // exactly the home pose
  for (int j = 0; j < 3; ++j) EXPECT_EQ(r.state.status[j], hal::kJointValid);

  // Move: each motor count is rounded once (|error| <= 1/2 count); theta3 = E3 - theta2 sums
  // two rounded counts (<= 1 count).
  r.plant.s.q << 0.3, -0.2, 0.5;
  ASSERT_EQ(r.read(), HalStatus::kOk);
  EXPECT_FALSE(r.backend.inputs().docked);
  EXPECT_NEAR(r.state.q(0), 0.3, 0.5 * kRadPerCount);
  EXPECT_NEAR(r.state.q(1), -0.2, 0.5 * kRadPerCount);
  EXPECT_NEAR(r.state.q(2), 0.5, 1.0 * kRadPerCount);
  // Joint 2 negated and joint 3 coupled: raw counts against the note's formulas.
  int counts[3];
  const double theta[3] = {0.3, -0.2, 0.5};
  r.transport.encoder_counts(theta, counts);
  EXPECT_NEAR(r.state.q(1), 0.23 - (counts[1] - d.encoder_home_counts[1]) * kRadPerCount, 1e-12);
  EXPECT_NEAR(r.state.q(2), -0.37 + (counts[2] - d.encoder_home_counts[2]) * kRadPerCount - (r.state.q(1) - 0.23),
              1e-12);
  // Velocity: backward difference over one packet (1 ms).
  EXPECT_NEAR(r.state.qd(0), (r.state.q(0) - 0.0) / 1e-3, 1e-9);
  EXPECT_EQ(r.state.sample_counter, r.backend.inputs().counter);
  EXPECT_EQ(r.state.timestamp_us, 1000u);
  // Gimbal pots A = 0x8000, B = 0x7FFF: top 11 bits 1024 and 1023.
  EXPECT_NEAR(r.backend.inputs().gimbal_ratio[0], 1024.0 / 2047.0, 1e-15);
  EXPECT_TRUE(r.backend.inputs().gimbal_valid[0]);
  EXPECT_FALSE(r.backend.inputs().button1);
  EXPECT_FALSE(r.backend.inputs().button2);
}

TEST(OmniRx, NotHomedUntilDockedAndEnableRefusals) {
  SimOmniConfig d;
  d.docked_packets = 0;  // starts out of the inkwell
  Rig<3> r(d);
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  EXPECT_FALSE(r.backend.homed());
  for (int j = 0; j < 3; ++j) EXPECT_EQ(r.state.status[j], hal::kJointValid | hal::kJointNotHomed);
  EXPECT_EQ(r.backend.enable(), HalStatus::kInvalidConfig);
  EXPECT_EQ(r.backend.last_error(), OmniError::kNotHomed);
  // Not homed: the dock LED asks for docking (fast flash), motors off.
  ASSERT_EQ(r.write(Vec<double, 3>::Constant(0.01)), HalStatus::kOk);
  EXPECT_EQ(r.transport.last_tx().control, po::control_word(false, po::DockLed::kFastFlash));
  r.transport.set_docked(true);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  EXPECT_TRUE(r.backend.homed());
  EXPECT_EQ(r.backend.enable(), HalStatus::kOk);

  Rig<3> uncal(SimOmniConfig{}, po::OmniBackendConfig{}, /*calibrated=*/false);
  ASSERT_EQ(uncal.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(uncal.read(), HalStatus::kOk);
  EXPECT_TRUE(uncal.backend.homed());
  EXPECT_EQ(uncal.backend.enable(), HalStatus::kInvalidConfig);
  EXPECT_EQ(uncal.backend.last_error(), OmniError::kNotCalibrated);
}

TEST(OmniRx, EncoderWrapIsContinuous) {
  SimOmniConfig d;  // motor 3 homes at 30000 counts: +1.4 rad = +3342 counts crosses +32767
  Rig<3> r(d);
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  bool wrapped = false;
  for (int k = 1; k <= 70; ++k) {
    r.plant.s.q(2) = 0.02 * k;
    ASSERT_EQ(r.read(), HalStatus::kOk) << k;
    EXPECT_NEAR(r.state.q(2), 0.02 * k, 0.5 * kRadPerCount) << k;
    int c[3];
    const double th[3] = {0.0, 0.0, 0.02 * k};
    r.transport.encoder_counts(th, c);
    wrapped = wrapped || c[2] > 32767;
  }
  EXPECT_TRUE(wrapped) << "the test did not cross the int16 wrap";
  EXPECT_EQ(r.backend.fault(), OmniFault::kNone);
}

TEST(OmniRx, DrainsQueuedPacketsAndUsesTheNewest) {
  Rig<3> r;
  r.transport.inject({SimOmniFault::kExtraPacket, 3, 1});
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  for (int k = 0; k < 3; ++k) ASSERT_EQ(r.read(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);  // period 3: two packets
  EXPECT_EQ(r.state.sample_counter, r.transport.counter());
  EXPECT_EQ(r.backend.omni_counters().packets, 5u);
  EXPECT_EQ(r.backend.counters().lost_samples, 0u);
}

// The backend in float (the loop's Scalar): q, qd converted once from the double angles.
TEST(OmniRx, FloatScalarBackend) {
  SimOmniConfig d;
  ScriptedPlant<2> plant;
  Transport<2> t(plant, d);
  OmniBackend<Transport<2>, float, 2> b(t, {}, calibration_for(d));
  ASSERT_EQ(b.configure(), HalStatus::kOk);
  hal::JointState<float, 2> s;
  ASSERT_EQ(b.read(s), HalStatus::kOk);
  plant.s.q << 0.3, -0.4;
  ASSERT_EQ(b.read(s), HalStatus::kOk);
  // Half a count of quantisation plus the float rounding of a value below 0.5 (<= 3e-8).
  EXPECT_NEAR(static_cast<double>(s.q(0)), 0.3, 0.5 * kRadPerCount + 3e-8);
  EXPECT_NEAR(static_cast<double>(s.q(1)), -0.4, 0.5 * kRadPerCount + 3e-8);
  ASSERT_EQ(b.enable(), HalStatus::kOk);
  hal::TorqueCommand<float, 2> cmd;
  cmd.torque << 0.01f, -0.02f;
  cmd.enable_mask = 3u;
  ASSERT_EQ(b.write(cmd), HalStatus::kOk);
  // Half a DAC count plus the float rounding of the command (<= 1e-9 N.m).
  EXPECT_NEAR(t.held_torque()(0), 0.01, 0.5 * 2.2e-4 + 1e-9);
  EXPECT_NEAR(t.held_torque()(1), -0.02, 0.5 * 2.2e-4 + 1e-9);
}

// ---------------------------------------------------------------------------------------------
// Transmit: torques to DAC values.

TEST(OmniTx, TorqueToDacThroughCalibratedScaleSignAndCoupling) {
  Rig<3> r;
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  // Disabled: zero torque and motors off whatever is commanded.
  ASSERT_EQ(r.write(Vec<double, 3>(0.05, 0.02, -0.03)), HalStatus::kOk);
  EXPECT_FALSE(r.transport.last_tx().motors_on());
  EXPECT_EQ(r.transport.last_tx().dac[0], po::kDacZero);
  EXPECT_EQ(r.transport.last_tx().control, po::control_word(false, po::DockLed::kSolid));
  ASSERT_EQ(r.backend.enable(), HalStatus::kOk);
  const Vec<double, 3> tau(0.05, 0.02, -0.03);
  ASSERT_EQ(r.write(tau), HalStatus::kOk);
  const po::TxPacket& p = r.transport.last_tx();
  EXPECT_TRUE(p.motors_on());
  // motor torques A^T tau = (0.05, -0.02 - 0.03, -0.03); signs (+, -, +); 2.2e-4 N.m/count.
  EXPECT_EQ(p.dac[0], 0x7FF + std::lround(0.05 / 2.2e-4));
  EXPECT_EQ(p.dac[1], 0x7FF + std::lround(-1.0 * -0.05 / 2.2e-4));
  EXPECT_EQ(p.dac[2], 0x7FF + std::lround(-0.03 / 2.2e-4));
  // The device's joint torques: each motor is within half a count; tau2 = tau_m3 - tau_m2 sums two.
  const Vec<double, 3> got = r.transport.held_torque();
  EXPECT_NEAR(got(0), tau(0), 0.5 * 2.2e-4);
  EXPECT_NEAR(got(1), tau(1), 1.0 * 2.2e-4);
  EXPECT_NEAR(got(2), tau(2), 0.5 * 2.2e-4);
  // Masked joints get zero.
  ASSERT_EQ(r.write(tau, 0b001u), HalStatus::kOk);
  EXPECT_EQ(r.transport.last_tx().dac[1], po::kDacZero);
  EXPECT_EQ(r.transport.last_tx().dac[2], po::kDacZero);
  // Saturation is counted, never silent.
  EXPECT_EQ(r.backend.omni_counters().dac_saturations, 0u);
  ASSERT_EQ(r.write(Vec<double, 3>(1.0, 0.0, 0.0)), HalStatus::kOk);
  EXPECT_EQ(r.transport.last_tx().dac[0], po::kDacMax);
  EXPECT_EQ(r.backend.omni_counters().dac_saturations, 1u);
  // Non-finite: rejected, the safe packet goes out.
  const std::size_t before = r.log_size();
  EXPECT_EQ(r.write(Vec<double, 3>(std::nan(""), 0.0, 0.0)), HalStatus::kMalformedInput);
  expect_safe_first(r.transport.log_entries(), before);
  EXPECT_EQ(r.backend.counters().malformed, 1u);
  // disable(): the safe packet immediately.
  ASSERT_EQ(r.write(tau), HalStatus::kOk);
  EXPECT_TRUE(r.transport.last_tx().motors_on());
  const std::size_t b2 = r.log_size();
  EXPECT_EQ(r.backend.disable(), HalStatus::kOk);
  expect_safe_first(r.transport.log_entries(), b2);
}

TEST(OmniTx, StudySubsetLeavesMotor2AtZero) {
  Rig<2> r;
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  ASSERT_EQ(r.backend.enable(), HalStatus::kOk);
  ASSERT_EQ(r.write(Vec<double, 2>(0.01, -0.02)), HalStatus::kOk);
  EXPECT_EQ(r.transport.last_tx().dac[1], po::kDacZero);  // the clamp holds joint 2
  EXPECT_NEAR(r.transport.held_torque()(0), 0.01, 0.5 * 2.2e-4);
  EXPECT_NEAR(r.transport.held_torque()(1), -0.02, 0.5 * 2.2e-4);
}

TEST(OmniTx, OptionalEnableBitToggle) {
  po::OmniBackendConfig bc;
  bc.toggle_enable_bit = true;
  Rig<3> r({}, bc);
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  ASSERT_EQ(r.backend.enable(), HalStatus::kOk);
  bool bits[6];
  for (bool& b : bits) {
    ASSERT_EQ(r.write(Vec<double, 3>::Zero()), HalStatus::kOk);
    b = r.transport.last_tx().motors_on();
  }
  const bool expected[6] = {true, false, true, true, false, true};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(bits[i], expected[i]) << i;
}

// ---------------------------------------------------------------------------------------------
// Faults: each ends with the safe packet before anything else, and latches.

template <int N>
void enable_and_drive(Rig<N>& r) {
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  ASSERT_EQ(r.backend.enable(), HalStatus::kOk);
  ASSERT_EQ(r.write(Vec<double, N>::Constant(0.01)), HalStatus::kOk);
  ASSERT_TRUE(r.transport.last_tx().motors_on());
}

template <int N>
void expect_latched(Rig<N>& r, HalStatus code, OmniFault fault, std::size_t log_before) {
  expect_safe_first(r.transport.log_entries(), log_before);
  EXPECT_EQ(r.backend.fault(), fault);
  EXPECT_FALSE(r.backend.enabled());
  if (r.transport.streaming()) {  // (after a bus reset the device hears nothing)
    EXPECT_FALSE(r.transport.last_tx().motors_on());
  }
  EXPECT_TRUE(r.transport.held_torque().isZero());
  EXPECT_EQ(r.backend.omni_counters().faults_by_kind[static_cast<int>(fault)], 1u);
  // Latched: read repeats the code, write sends zero, enable is refused.
  EXPECT_EQ(r.read(), code);
  EXPECT_EQ(r.write(Vec<double, N>::Constant(0.01)), HalStatus::kOk);
  if (r.transport.streaming()) {
    EXPECT_FALSE(r.transport.last_tx().motors_on());
  }
  EXPECT_TRUE(is_safe_packet(r.transport.log_entries().back()));
  EXPECT_EQ(r.backend.enable(), HalStatus::kDeviceFault);
}

TEST(OmniFaults, ShortAndLongPackets) {
  for (std::uint32_t len : {20u, 43u, 48u}) {
    Rig<3> r;
    SimOmniInjection j{SimOmniFault::kBadLength, 2, 1};
    j.length = len;
    r.transport.inject(j);
    enable_and_drive(r);
    ASSERT_EQ(r.read(), HalStatus::kOk);
    const std::size_t before = r.log_size();
    EXPECT_EQ(r.read(), HalStatus::kMalformedInput) << len;
    expect_latched(r, HalStatus::kMalformedInput, OmniFault::kShortPacket, before);
    EXPECT_EQ(r.backend.counters().malformed, 1u);
    // A short packet does not break the encoder track: reset keeps homing, no restart.
    EXPECT_EQ(r.backend.reset_fault(), HalStatus::kOk);
    EXPECT_TRUE(r.backend.homed());
    EXPECT_EQ(r.backend.omni_counters().restarts, 0u);
    EXPECT_EQ(r.read(), HalStatus::kOk);
  }
}

TEST(OmniFaults, CounterJumpCountsLostPacketsAndFaultsBeyondTheLimit) {
  {
    Rig<3> r;  // max_lost_packets = 5
    r.transport.inject({SimOmniFault::kDrop, 2, 3});
    enable_and_drive(r);
    ASSERT_EQ(r.read(), HalStatus::kOk);  // packet 1
    for (int k = 0; k < 3; ++k) EXPECT_EQ(r.read(), HalStatus::kTimeout);  // 2..4 dropped
    EXPECT_EQ(r.read(), HalStatus::kOk);                                   // 5: gap of 3
    EXPECT_EQ(r.backend.omni_counters().lost_packets, 3u);
    EXPECT_EQ(r.backend.fault(), OmniFault::kNone);
  }
  {
    Rig<3> r;
    r.transport.inject({SimOmniFault::kDrop, 2, 6});
    enable_and_drive(r);
    ASSERT_EQ(r.read(), HalStatus::kOk);
    for (int k = 0; k < 6; ++k) EXPECT_EQ(r.read(), HalStatus::kTimeout);
    EXPECT_TRUE(r.transport.last_tx().motors_on());  // still within the no-data timeout
    const std::size_t before = r.log_size();
    EXPECT_EQ(r.read(), HalStatus::kBusError);
    expect_latched(r, HalStatus::kBusError, OmniFault::kCounterJump, before);
    EXPECT_EQ(r.backend.omni_counters().lost_packets, 6u);
    EXPECT_EQ(r.backend.reset_fault(), HalStatus::kOk);
    EXPECT_FALSE(r.backend.homed());  // encoder continuity is not guaranteed across the gap
  }
}

TEST(OmniFaults, StuckDataIsStaleThenAFault) {
  po::OmniBackendConfig bc;
  bc.stuck_timeout_us = 10000;  // 10 identical packets
  Rig<3> r({}, bc);
  r.transport.inject({SimOmniFault::kRepeat, 3, 100});
  enable_and_drive(r);
  for (int k = 1; k <= 2; ++k) ASSERT_EQ(r.read(), HalStatus::kOk);
  int stale = 0;
  std::size_t before = 0;
  HalStatus s = HalStatus::kStaleData;
  while (s == HalStatus::kStaleData && stale < 50) {
    before = r.log_size();
    s = r.read();
    if (s == HalStatus::kStaleData) ++stale;
  }
  EXPECT_EQ(s, HalStatus::kDeviceFault);
  // First repeat at t0 (stale), fault when now - t0 >= 10 ms: 10 stale reads, the 11th faults.
  EXPECT_EQ(stale, 10);
  expect_latched(r, HalStatus::kDeviceFault, OmniFault::kStuckData, before);
  EXPECT_EQ(r.backend.counters().stale_samples, 10u);
}

TEST(OmniFaults, NoDataTimesOutThenFaults) {
  po::OmniBackendConfig bc;
  bc.no_data_timeout_us = 20000;
  bc.max_lost_packets = 1000;
  Rig<3> r({}, bc);
  r.transport.inject({SimOmniFault::kDrop, 2, 1000});
  enable_and_drive(r);
  ASSERT_EQ(r.read(), HalStatus::kOk);  // packet 1 at t = 1 ms
  int timeouts = 0;
  HalStatus s = HalStatus::kTimeout;
  std::size_t before = 0;
  while (s == HalStatus::kTimeout && timeouts < 100) {
    before = r.log_size();
    s = r.read();
    if (s == HalStatus::kTimeout) ++timeouts;
  }
  EXPECT_EQ(s, HalStatus::kBusError);
  EXPECT_EQ(timeouts, 20);  // t = 2..21 ms are within 20 ms of the last packet; 22 ms faults
  expect_latched(r, HalStatus::kBusError, OmniFault::kNoData, before);
  EXPECT_EQ(r.backend.counters().lost_samples, 20u);
}

TEST(OmniFaults, BusResetStopsThenResetFaultRerunsTheStartSequence) {
  Rig<3> r;
  r.transport.inject({SimOmniFault::kBusReset, 3, 1});
  enable_and_drive(r);
  for (int k = 1; k <= 2; ++k) ASSERT_EQ(r.read(), HalStatus::kOk);
  EXPECT_EQ(r.read(), HalStatus::kTimeout);  // period 3: the reset stops the stream
  const std::size_t before = r.log_size();
  EXPECT_EQ(r.read(), HalStatus::kBusError);  // the notification is taken first
  expect_latched(r, HalStatus::kBusError, OmniFault::kBusReset, before);
  EXPECT_FALSE(r.transport.streaming());
  // Fault reset: the whole sequence again, after which the device streams on the new channels.
  const std::size_t b2 = r.log_size();
  ASSERT_EQ(r.backend.reset_fault(), HalStatus::kOk);
  EXPECT_EQ(r.backend.omni_counters().restarts, 1u);
  bool saw_stream_on = false, saw_vendor_read = false;
  for (std::size_t i = b2; i < r.log_size(); ++i) {
    const auto& e = r.transport.log_entries()[i];
    saw_vendor_read = saw_vendor_read || (e.kind == SimOmniLogEntry::kRead && e.addr == po::kConfigRomVendorQuadlet);
    saw_stream_on = saw_stream_on || (e.kind == SimOmniLogEntry::kWrite && e.addr == po::kStreamRegister && e.bytes[0] == 8);
  }
  EXPECT_TRUE(saw_vendor_read);
  EXPECT_TRUE(saw_stream_on);
  EXPECT_TRUE(r.transport.streaming());
  EXPECT_EQ(r.transport.reg_1000(), r.backend.tx_channel());
  EXPECT_FALSE(r.backend.homed());  // the device may have been power-cycled: home again
  EXPECT_EQ(r.backend.enable(), HalStatus::kInvalidConfig);
  r.transport.set_docked(true);
  EXPECT_EQ(r.read(), HalStatus::kOk);  // the packet queued at the stream start (not docked yet)
  EXPECT_EQ(r.read(), HalStatus::kOk);
  EXPECT_TRUE(r.backend.homed());
  EXPECT_EQ(r.backend.enable(), HalStatus::kOk);
}

TEST(OmniFaults, ResetFaultFailsWhileTheDeviceIsGone) {
  Rig<3> r;
  enable_and_drive(r);
  r.transport.bus_reset();
  r.transport.set_available(false);  // unplugged: the reset came from that
  EXPECT_EQ(r.read(), HalStatus::kBusError);
  EXPECT_EQ(r.backend.fault(), OmniFault::kBusReset);
  EXPECT_EQ(r.backend.reset_fault(), HalStatus::kDeviceFault);  // no Omni found: cause persists
  EXPECT_EQ(r.backend.fault(), OmniFault::kBusReset);
  r.transport.set_available(true);
  EXPECT_EQ(r.backend.reset_fault(), HalStatus::kOk);
}

TEST(OmniFaults, ImplausibleEncoderStepIsAFault) {
  Rig<3> r;
  r.transport.inject({SimOmniFault::kEncoderGlitch, 4, 1});  // motor 1 +5000 counts for one packet
  enable_and_drive(r);
  for (int k = 1; k <= 3; ++k) ASSERT_EQ(r.read(), HalStatus::kOk);
  const std::size_t before = r.log_size();
  EXPECT_EQ(r.read(), HalStatus::kMalformedInput);
  expect_latched(r, HalStatus::kMalformedInput, OmniFault::kEncoderJump, before);
}

TEST(OmniFaults, LockedJoint2MovingIsAFault) {
  Rig<2> r;
  enable_and_drive(r);
  ASSERT_EQ(r.read(), HalStatus::kOk);
  // The clamp slips: joint 2 moves by more than the 0.05 rad tolerance. The device builds
  // theta2 from its config, so emulate the slip by moving encoder 2 via a glitch of 150 counts
  // (0.063 rad) that then persists.
  r.transport.inject({SimOmniFault::kEncoderGlitch, 2, 1000, 20, 1, 150});
  const std::size_t before = r.log_size();
  EXPECT_EQ(r.read(), HalStatus::kDeviceFault);
  expect_latched(r, HalStatus::kDeviceFault, OmniFault::kLockedJointMoved, before);
}

TEST(OmniFaults, TransmitFailureLatchesTransportError) {
  Rig<3> r;
  r.transport.inject({SimOmniFault::kTransmitFail, 2, 1});
  enable_and_drive(r);
  ASSERT_EQ(r.read(), HalStatus::kOk);  // period 1
  ASSERT_EQ(r.write(Vec<double, 3>::Constant(0.01)), HalStatus::kOk);
  EXPECT_TRUE(r.transport.last_tx().motors_on());
  ASSERT_EQ(r.read(), HalStatus::kOk);  // period 2: nothing can be sent
  EXPECT_EQ(r.write(Vec<double, 3>::Constant(0.01)), HalStatus::kBusError);
  EXPECT_EQ(r.backend.counters().write_errors, 1u);
  // The torque packet, then the safe packet tried at once: both fail in this period.
  EXPECT_EQ(r.backend.omni_counters().transmit_errors, 2u);
  EXPECT_EQ(r.backend.fault(), OmniFault::kTransportError);
  EXPECT_EQ(r.backend.omni_counters().faults_by_kind[static_cast<int>(OmniFault::kTransportError)], 1u);
  EXPECT_EQ(r.backend.counters().faults, 1u);
  EXPECT_EQ(r.backend.counters().bus_errors, 1u);
  EXPECT_FALSE(r.backend.enabled());
  // Latched: read returns the code, the next write is the safe packet, enable is refused.
  EXPECT_EQ(r.read(), HalStatus::kBusError);  // period 3
  EXPECT_EQ(r.write(Vec<double, 3>::Constant(0.01)), HalStatus::kOk);
  EXPECT_TRUE(is_safe_packet(r.transport.log_entries().back()));
  EXPECT_FALSE(r.transport.last_tx().motors_on());
  EXPECT_TRUE(r.transport.held_torque().isZero());
  EXPECT_EQ(r.backend.enable(), HalStatus::kDeviceFault);
  EXPECT_EQ(r.backend.counters().faults, 1u);  // counted once, not per write while latched
  // reset_fault() re-runs the start sequence; the device must be homed again before enable.
  ASSERT_EQ(r.backend.reset_fault(), HalStatus::kOk);
  EXPECT_EQ(r.backend.omni_counters().restarts, 1u);
  EXPECT_EQ(r.backend.fault(), OmniFault::kNone);
  EXPECT_EQ(r.backend.enable(), HalStatus::kInvalidConfig);
}

// ---------------------------------------------------------------------------------------------
// The cycle allocates nothing (also through faults and fault resets, which re-run the start
// sequence on the simulated device).

TEST(OmniCycle, ReadWriteFaultAndResetAllocateNothing) {
  Rig<3> r;
  r.transport.inject({SimOmniFault::kBadLength, 100, 1});
  r.transport.inject({SimOmniFault::kBusReset, 300, 1});
  r.transport.inject({SimOmniFault::kDrop, 500, 3});
  r.transport.inject({SimOmniFault::kRepeat, 700, 5});
  ASSERT_EQ(r.backend.configure(), HalStatus::kOk);
  g_allocations = 0;
  g_counting = true;
  int faults = 0;
  for (int k = 0; k < 1000; ++k) {
    if (r.read() != HalStatus::kOk && r.backend.fault() != OmniFault::kNone) {
      ++faults;
      r.transport.set_docked(true);
      (void)r.backend.reset_fault();
    }
    if (r.backend.homed() && !r.backend.enabled() && r.backend.fault() == OmniFault::kNone) {
      r.transport.set_docked(false);
      (void)r.backend.enable();
    }
    (void)r.write(Vec<double, 3>::Constant(0.001));
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(faults, 2);  // the short packet and the bus reset (the drop and repeats are within limits)
  EXPECT_EQ(r.transport.log_dropped(), 0u);
}

// ---------------------------------------------------------------------------------------------
// Calibration file.

TEST(OmniCalibrationFile, ParsesValidatesAndRoundTrips) {
  const std::string text = R"({"format": "nldo-omni-calibration", "version": 1, "serial": "10234500678",
    "home_angle_rad": [0.0, 0.23, -0.37],
    "motors": [{"nm_per_count": 2.2e-4, "sign": 1}, {"nm_per_count": 2.1e-4, "sign": -1},
               {"nm_per_count": 2.3e-4, "sign": 1}]})";
  po::OmniCalibration c;
  std::string err;
  ASSERT_TRUE(po::parse_omni_calibration(text, c, err)) << err;
  EXPECT_TRUE(c.torque_calibrated);
  EXPECT_EQ(c.motor[1].nm_per_count, 2.1e-4);
  EXPECT_EQ(c.motor[1].sign, -1);
  EXPECT_EQ(c.home_angle_rad[2], -0.37);
  EXPECT_STREQ(c.serial, "10234500678");
  po::OmniCalibration back;
  ASSERT_TRUE(po::parse_omni_calibration(po::omni_calibration_to_json(c), back, err)) << err;
  for (int m = 0; m < 3; ++m) {
    EXPECT_EQ(back.motor[m].nm_per_count, c.motor[m].nm_per_count);
    EXPECT_EQ(back.motor[m].sign, c.motor[m].sign);
    EXPECT_EQ(back.home_angle_rad[m], c.home_angle_rad[m]);
  }
  // From a file.
  const std::string path = ::testing::TempDir() + "omni_cal.json";
  std::ofstream(path) << text;
  po::OmniCalibration f;
  ASSERT_TRUE(po::load_omni_calibration(path, f, err)) << err;
  EXPECT_EQ(f.motor[2].nm_per_count, 2.3e-4);
  std::remove(path.c_str());
  EXPECT_FALSE(po::load_omni_calibration(path, f, err));
  EXPECT_NE(err.find("cannot open"), std::string::npos);
}

TEST(OmniCalibrationFile, ErrorsNameTheField) {
  const std::string head = R"({"format": "nldo-omni-calibration", "version": 1, "home_angle_rad": [0, 0, 0])";
  auto error_of = [](const std::string& t) {
    po::OmniCalibration c;
    std::string e;
    EXPECT_FALSE(po::parse_omni_calibration(t, c, e)) << t;
    return e;
  };
  po::OmniCalibration c;
  std::string e;
  ASSERT_TRUE(po::parse_omni_calibration(head + "}", c, e)) << e;
  EXPECT_FALSE(c.torque_calibrated);  // no motors: streams, refuses enable()
  EXPECT_NE(error_of(head + R"(, "motor": []})").find("unknown key 'motor'"), std::string::npos);
  EXPECT_NE(error_of(head + R"(, "motors": [{"nm_per_count": 1e-4, "sign": 2}, {"nm_per_count": 1e-4, "sign": 1},
                                 {"nm_per_count": 1e-4, "sign": 1}]})")
                .find("sign"),
            std::string::npos);
  EXPECT_NE(error_of(head + R"(, "motors": [{"nm_per_count": -1e-4, "sign": 1}, {"nm_per_count": 1e-4, "sign": 1},
                                 {"nm_per_count": 1e-4, "sign": 1}]})")
                .find("nm_per_count"),
            std::string::npos);
  EXPECT_NE(error_of(head + R"(, "serial": "123"})").find("serial"), std::string::npos);
  EXPECT_NE(error_of(R"({"format": "x", "version": 1, "home_angle_rad": [0, 0, 0]})").find("format"), std::string::npos);
  EXPECT_NE(error_of("{nope").find("JSON"), std::string::npos);
}

}  // namespace
}  // namespace nldo::test
