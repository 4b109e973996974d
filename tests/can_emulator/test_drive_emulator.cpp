// The CiA 402 drive emulator (host_sim/include/nldo_sim/can/drive_emulator.hpp) against
// scripted master frames over the in-memory LoopbackBus, without kernel CAN. The expected
// frames are written out byte by byte from CiA 301 / CiA 402 (not with the master's codec), so
// the emulator and the master are checked against the standard, not against each other.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "nldo_hal/can/loopback_bus.hpp"
#include "nldo_sim/can/drive_emulator.hpp"
// Two drives on a LoopbackBus<512>: not an instance the library compiles, so this file does.
#include "nldo_sim/can/drive_emulator_impl.hpp"

namespace nldo::test {
namespace {

using hal::can::CanFrame;
using Bus = hal::can::LoopbackBus<512, 4>;
using Endpoint = Bus::Endpoint;
using Emulator = sim::can::DriveEmulator<2, Endpoint>;
using hal::can::cia402::DriveState;
using NmtState = hal::can::canopen::NmtState;

constexpr std::uint8_t kNode1 = 5, kNode2 = 9;

CanFrame frame(std::uint32_t id, std::initializer_list<int> bytes) {
  CanFrame f;
  f.id = id;
  f.len = static_cast<std::uint8_t>(bytes.size());
  int i = 0;
  for (int b : bytes) f.data[i++] = static_cast<std::uint8_t>(b);
  return f;
}

std::uint32_t le32(const CanFrame& f, int at) {
  return static_cast<std::uint32_t>(f.data[at]) | (static_cast<std::uint32_t>(f.data[at + 1]) << 8) |
         (static_cast<std::uint32_t>(f.data[at + 2]) << 16) | (static_cast<std::uint32_t>(f.data[at + 3]) << 24);
}
int le16(const CanFrame& f, int at) { return f.data[at] | (f.data[at + 1] << 8); }

// A master endpoint, two drives (nodes 5 and 9) on one bus, and a simulated clock.
struct Rig {
  Bus bus;
  Endpoint master, drives;
  Emulator emu;
  std::uint64_t now_us = 0;

  explicit Rig(bool fd = false, bool power = true) {
    bus.attach(master);
    bus.attach(drives);
    Emulator::Config c;
    c.drive[0].node_id = kNode1;
    c.drive[1].node_id = kNode2;
    c.drive[1].direction = -1;
    c.fd = fd;
    Endpoint* buses[] = {&drives};
    EXPECT_EQ(emu.configure(c, buses, 1).code, sim::can::EmulatorError::kNone);
    if (power) {
      emu.power_on();
      emu.poll(now_us);
      take();
    }
  }

  // Sends frames as the master, lets the drives run once, returns what they answered.
  std::vector<CanFrame> exchange(std::initializer_list<CanFrame> frames) {
    for (const CanFrame& f : frames) EXPECT_EQ(master.send(&f, 1).frames, 1);
    emu.poll(now_us);
    return take();
  }
  std::vector<CanFrame> take() {
    std::vector<CanFrame> out;
    CanFrame buf[64];
    for (;;) {
      const auto r = master.receive(buf, 64);
      out.insert(out.end(), buf, buf + r.frames);
      if (r.frames < 64) return out;
    }
  }
  std::vector<CanFrame> sync() {
    now_us += 1000;
    return exchange({frame(0x080, {})});
  }
  // One expedited SDO request; the single reply.
  CanFrame sdo(std::uint8_t node, std::initializer_list<int> bytes) {
    const std::vector<CanFrame> r = exchange({frame(0x600u + node, bytes)});
    EXPECT_EQ(r.size(), 1u);
    if (r.empty()) return CanFrame{};
    EXPECT_EQ(r[0].id, 0x580u + node);
    EXPECT_EQ(r[0].len, 8);
    return r[0];
  }
  // Expedited download of `size` bytes (command 0x23 / 0x2B / 0x2F: n = 4 - size, e = s = 1).
  CanFrame write(std::uint8_t node, int index, int sub, std::uint32_t v, int size) {
    const int cmd = size == 4 ? 0x23 : size == 2 ? 0x2B : 0x2F;
    return sdo(node, {cmd, index & 0xFF, index >> 8, sub, static_cast<int>(v & 0xFF), static_cast<int>((v >> 8) & 0xFF),
                      static_cast<int>((v >> 16) & 0xFF), static_cast<int>(v >> 24)});
  }
  CanFrame read(std::uint8_t node, int index, int sub) { return sdo(node, {0x40, index & 0xFF, index >> 8, sub, 0, 0, 0, 0}); }
  void start_all() { exchange({frame(0x000, {0x01, 0})}); }
  // RPDO1 at its default mapping: controlword (u16) + target torque (i16).
  void rpdo(std::uint8_t node, int cw, int torque_permille) {
    exchange({frame(0x200u + node, {cw & 0xFF, (cw >> 8) & 0xFF, torque_permille & 0xFF, (torque_permille >> 8) & 0xFF})});
  }
};

void expect_written(const CanFrame& r) { EXPECT_EQ(r.data[0], 0x60) << "abort 0x" << std::hex << le32(r, 4); }
void expect_abort(const CanFrame& r, std::uint32_t code) {
  EXPECT_EQ(r.data[0], 0x80);
  EXPECT_EQ(le32(r, 4), code) << std::hex << "got 0x" << le32(r, 4) << " want 0x" << code;
}

const CanFrame* find(const std::vector<CanFrame>& v, std::uint32_t id) {
  for (const CanFrame& f : v)
    if (f.id == id) return &f;
  return nullptr;
}
int count(const std::vector<CanFrame>& v, std::uint32_t id) {
  int n = 0;
  for (const CanFrame& f : v) n += f.id == id ? 1 : 0;
  return n;
}

// ---- NMT --------------------------------------------------------------------------------------
TEST(DriveEmulatorNmt, PowerOnSendsBootUpAndEntersPreOperational) {
  Rig rig(false, false);
  rig.emu.power_on();
  rig.emu.poll(0);
  const std::vector<CanFrame> f = rig.take();
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].id, 0x700u + kNode1);
  EXPECT_EQ(f[0].len, 1);
  EXPECT_EQ(f[0].data[0], 0x00);
  EXPECT_EQ(f[1].id, 0x700u + kNode2);
  EXPECT_EQ(rig.emu.nmt_state(0), NmtState::kPreOperational);
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);
}

TEST(DriveEmulatorNmt, StartStopPreOperationalAndResets) {
  Rig rig;
  rig.exchange({frame(0x000, {0x01, kNode2})});  // start node 9 only
  EXPECT_EQ(rig.emu.nmt_state(0), NmtState::kPreOperational);
  EXPECT_EQ(rig.emu.nmt_state(1), NmtState::kOperational);
  // PDOs only in operational: one SYNC gives node 9's two TPDOs, none from node 5.
  std::vector<CanFrame> s = rig.sync();
  EXPECT_EQ(count(s, 0x180u + kNode1), 0);
  EXPECT_EQ(count(s, 0x180u + kNode2), 1);
  EXPECT_EQ(count(s, 0x280u + kNode2), 1);
  rig.exchange({frame(0x000, {0x02, 0})});  // stop all
  EXPECT_EQ(rig.emu.nmt_state(0), NmtState::kStopped);
  EXPECT_EQ(rig.emu.nmt_state(1), NmtState::kStopped);
  // Stopped: the SDO server is silent.
  EXPECT_TRUE(rig.exchange({frame(0x600u + kNode1, {0x40, 0x41, 0x60, 0, 0, 0, 0, 0})}).empty());
  EXPECT_EQ(rig.emu.counters(0).sdo_ignored, 1u);
  rig.exchange({frame(0x000, {0x80, kNode1})});
  EXPECT_EQ(rig.emu.nmt_state(0), NmtState::kPreOperational);

  // Reset communication: boot-up again, the PDO parameters back to defaults, the power state kept.
  expect_written(rig.write(kNode1, 0x1800, 1, 0x80000185u, 4));
  expect_written(rig.write(kNode1, 0x6040, 0, 0x06, 2));
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kReadyToSwitchOn);
  std::vector<CanFrame> b = rig.exchange({frame(0x000, {0x82, kNode1})});
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].id, 0x700u + kNode1);
  EXPECT_EQ(b[0].data[0], 0x00);
  EXPECT_TRUE(rig.emu.tpdo(0, 0).valid());
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kReadyToSwitchOn);
  // Reset node: everything, including the power state machine.
  b = rig.exchange({frame(0x000, {0x81, kNode1})});
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].id, 0x700u + kNode1);
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(rig.emu.nmt_state(0), NmtState::kPreOperational);
}

// ---- SDO server ---------------------------------------------------------------------------------
TEST(DriveEmulatorSdo, ExpeditedUploadAndDownload) {
  Rig rig;
  CanFrame r = rig.read(kNode1, 0x6076, 0);
  EXPECT_EQ(r.data[0], 0x43);  // upload response, expedited, size indicated, 4 bytes
  EXPECT_EQ(le16(r, 1), 0x6076);
  EXPECT_EQ(r.data[3], 0);
  EXPECT_EQ(le32(r, 4), 318u);
  r = rig.read(kNode1, 0x1000, 0);
  EXPECT_EQ(le32(r, 4), 0x00020192u);  // CiA 402 servo drive
  r = rig.read(kNode1, 0x6041, 0);
  EXPECT_EQ(r.data[0], 0x4B);  // 2 bytes
  EXPECT_EQ(le16(r, 4) & 0x4F, 0x40);  // switch on disabled
  expect_written(rig.write(kNode1, 0x1017, 0, 250, 2));
  r = rig.read(kNode1, 0x1017, 0);
  EXPECT_EQ(r.data[0], 0x4B);
  EXPECT_EQ(le16(r, 4), 250);
  expect_written(rig.write(kNode1, 0x6060, 0, 10, 1));
  r = rig.read(kNode1, 0x6061, 0);
  EXPECT_EQ(r.data[0], 0x4F);  // 1 byte
  EXPECT_EQ(r.data[4], 10);
  // Expedited without the size bit (0x22): the object's own size is taken.
  r = rig.sdo(kNode1, {0x22, 0x72, 0x60, 0, 0xE8, 0x03, 0, 0});
  expect_written(r);
  EXPECT_EQ(le16(rig.read(kNode1, 0x6072, 0), 4), 1000);
  // The other node is untouched.
  EXPECT_EQ(le16(rig.read(kNode2, 0x1017, 0), 4), 0);
  EXPECT_EQ(rig.emu.counters(0).sdo_aborts, 0u);
}

TEST(DriveEmulatorSdo, AbortCodes) {
  Rig rig;
  expect_abort(rig.read(kNode1, 0x2000, 0), 0x06020000u);           // no such object
  expect_abort(rig.read(kNode1, 0x1404, 1), 0x06020000u);           // RPDO5 does not exist
  expect_abort(rig.read(kNode1, 0x6041, 1), 0x06090011u);           // no such sub-index
  expect_abort(rig.read(kNode1, 0x1400, 3), 0x06090011u);
  expect_abort(rig.write(kNode1, 0x6041, 0, 0, 2), 0x06010002u);    // statusword is read-only
  expect_abort(rig.write(kNode1, 0x6076, 0, 1000, 4), 0x06010002u); // rated torque is read-only
  expect_abort(rig.write(kNode1, 0x1400, 0, 2, 1), 0x06010002u);    // number of entries
  expect_abort(rig.write(kNode1, 0x6040, 0, 6, 4), 0x06070010u);    // u16 written with 4 bytes
  expect_abort(rig.write(kNode1, 0x6060, 0, 8, 1), 0x06090030u);    // CSP: only CST (10) here
  expect_abort(rig.sdo(kNode1, {0x21, 0x40, 0x60, 0, 4, 0, 0, 0}), 0x06010000u);  // segmented
  expect_abort(rig.sdo(kNode1, {0xE0, 0x40, 0x60, 0, 0, 0, 0, 0}), 0x05040001u);  // no such command
  // Mapping rules: entries only while the PDO is not valid and sub 0 = 0.
  expect_abort(rig.write(kNode1, 0x1600, 1, 0x60400010u, 4), 0x06010000u);
  expect_written(rig.write(kNode1, 0x1400, 1, 0x80000205u, 4));
  expect_abort(rig.write(kNode1, 0x1600, 1, 0x60400010u, 4), 0x06010000u);  // sub 0 still 2
  expect_written(rig.write(kNode1, 0x1600, 0, 0, 1));
  expect_abort(rig.write(kNode1, 0x1600, 1, 0x60410010u, 4), 0x06040041u);  // statusword into an RPDO
  expect_abort(rig.write(kNode1, 0x1600, 1, 0x60400020u, 4), 0x06040041u);  // wrong length
  expect_abort(rig.write(kNode1, 0x1600, 1, 0x20000010u, 4), 0x06040041u);  // unknown object
  // TPDO: 3 x 32 bits = 12 bytes do not fit a classic frame.
  expect_written(rig.write(kNode1, 0x1800, 1, 0x80000185u, 4));
  expect_written(rig.write(kNode1, 0x1A00, 0, 0, 1));
  for (int s = 1; s <= 3; ++s) expect_written(rig.write(kNode1, 0x1A00, s, s == 2 ? 0x606C0020u : 0x60640020u, 4));
  expect_abort(rig.write(kNode1, 0x1A00, 0, 3, 1), 0x06040042u);
  expect_abort(rig.write(kNode1, 0x1A00, 0, 9, 1), 0x06090030u);  // more than 8 entries
  // A valid PDO's COB-ID changes only through not-valid.
  expect_abort(rig.write(kNode1, 0x1801, 1, 0x00000299u, 4), 0x06090030u);
  // Event-driven TPDOs are not produced by this emulator: refused rather than ignored.
  expect_abort(rig.write(kNode1, 0x1800, 2, 255, 1), 0x06090030u);
  // PDO parameters are written in pre-operational; in operational: device state.
  rig.start_all();
  expect_abort(rig.write(kNode1, 0x1400, 2, 1, 1), 0x08000022u);
  expect_abort(rig.write(kNode1, 0x1A01, 0, 0, 1), 0x08000022u);
  EXPECT_EQ(rig.emu.counters(0).sdo_aborts, 22u);  // one per expect_abort above
}

// ---- PDOs: the drive honours the mapping the master writes ---------------------------------------
TEST(DriveEmulatorPdo, TpdoAndRpdoFollowTheWrittenMapping) {
  Rig rig;
  const std::uint8_t n = kNode1;
  // RPDO2 on 0x310: target torque first, then controlword; RPDO1 disabled.
  expect_written(rig.write(n, 0x1400, 1, 0x80000205u, 4));
  expect_written(rig.write(n, 0x1401, 1, 0x80000305u, 4));
  expect_written(rig.write(n, 0x1601, 0, 0, 1));
  expect_written(rig.write(n, 0x1601, 1, 0x60710010u, 4));
  expect_written(rig.write(n, 0x1601, 2, 0x60400010u, 4));
  expect_written(rig.write(n, 0x1601, 0, 2, 1));
  expect_written(rig.write(n, 0x1401, 1, 0x00000310u, 4));  // valid on a non-default id
  // TPDO1: position first, then statusword and mode display; TPDO2 disabled.
  expect_written(rig.write(n, 0x1800, 1, 0x80000185u, 4));
  expect_written(rig.write(n, 0x1801, 1, 0x80000285u, 4));
  expect_written(rig.write(n, 0x1A00, 0, 0, 1));
  expect_written(rig.write(n, 0x1A00, 1, 0x60640020u, 4));
  expect_written(rig.write(n, 0x1A00, 2, 0x60410010u, 4));
  expect_written(rig.write(n, 0x1A00, 3, 0x60610008u, 4));
  expect_written(rig.write(n, 0x1A00, 0, 3, 1));
  expect_written(rig.write(n, 0x1800, 2, 2, 1));  // every 2nd SYNC
  expect_written(rig.write(n, 0x1800, 1, 0x00000185u, 4));
  expect_written(rig.write(n, 0x6060, 0, 10, 1));
  EXPECT_EQ(le32(rig.read(n, 0x1A00, 2), 4), 0x60410010u);
  rig.start_all();

  rig.emu.set_actual(0, 0.25, 0.0);
  // 0.25 rad through a 100:1 gear on a 17-bit encoder: 0.25 / (2 pi / 100) * 131072 increments.
  const std::int32_t expected = static_cast<std::int32_t>(std::lround(0.25 / (kTwoPi / 100.0) * 131072.0));
  std::vector<CanFrame> s = rig.sync();
  EXPECT_EQ(count(s, 0x185), 0);  // type 2: not on the first SYNC
  EXPECT_EQ(count(s, 0x285), 0);  // disabled
  s = rig.sync();
  const CanFrame* t = find(s, 0x185);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->len, 7);
  EXPECT_EQ(static_cast<std::int32_t>(le32(*t, 0)), expected);
  EXPECT_EQ(le16(*t, 4) & 0x4F, 0x40);
  EXPECT_EQ(t->data[6], 10);
  // The RPDO on 0x310 with the swapped layout drives the state machine.
  auto rpdo2 = [&](int torque, int cw) {
    rig.exchange({frame(0x310, {torque & 0xFF, (torque >> 8) & 0xFF, cw & 0xFF, cw >> 8})});
  };
  rpdo2(0, 0x06);
  rig.sync();
  rpdo2(0, 0x07);
  rig.sync();
  rpdo2(123, 0x0F);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 0);  // synchronous RPDO: nothing before the SYNC
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kOperationEnabled);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 123);
  // 123 per mille of 0.318 N.m through 100:1 (no losses): 0.123 * 0.318 * 100 N.m at the joint.
  EXPECT_NEAR(rig.emu.applied_torque(0), 0.123 * 0.318 * 100.0, 1e-12);
  // The old default id no longer reaches the drive: counted as not ours.
  const std::uint32_t ignored = rig.emu.bus_counters(0).rx_ignored;
  rig.exchange({frame(0x205, {0x0F, 0, 0x10, 0x00})});
  EXPECT_EQ(rig.emu.counters(0).rpdos_received, 3u);
  EXPECT_EQ(rig.emu.bus_counters(0).rx_ignored, ignored + 1);
}

TEST(DriveEmulatorPdo, EventDrivenRpdoActsOnReceptionAndShortRpdoIsRejectedWithEmcy) {
  Rig rig;
  expect_written(rig.write(kNode1, 0x1400, 2, 255, 1));  // RPDO1 event driven
  expect_written(rig.write(kNode1, 0x6060, 0, 10, 1));
  rig.start_all();
  rig.rpdo(kNode1, 0x06, 0);
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kReadyToSwitchOn);  // at once, no SYNC
  rig.rpdo(kNode1, 0x0F, -200);
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kOperationEnabled);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), -200);
  // 3 bytes for a 4-byte mapping: not processed, EMCY 0x8210.
  const std::vector<CanFrame> e = rig.exchange({frame(0x205, {0x0F, 0, 0x10})});
  const CanFrame* em = find(e, 0x080u + kNode1);
  ASSERT_NE(em, nullptr);
  EXPECT_EQ(em->len, 8);
  EXPECT_EQ(le16(*em, 0), 0x8210);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), -200);
  EXPECT_EQ(rig.emu.counters(0).rpdos_malformed, 1u);
}

TEST(DriveEmulatorPdo, CanFdFramesAndLongMappings) {
  Rig rig(/*fd=*/true);
  const std::uint8_t n = kNode2;
  expect_written(rig.write(n, 0x1800, 1, 0x80000189u, 4));
  expect_written(rig.write(n, 0x1A00, 0, 0, 1));
  expect_written(rig.write(n, 0x1A00, 1, 0x60410010u, 4));
  expect_written(rig.write(n, 0x1A00, 2, 0x60640020u, 4));
  expect_written(rig.write(n, 0x1A00, 3, 0x606C0020u, 4));
  expect_written(rig.write(n, 0x1A00, 0, 3, 1));  // 10 bytes: legal on CAN FD
  expect_written(rig.write(n, 0x1800, 1, 0x00000189u, 4));
  rig.start_all();
  rig.emu.set_actual(1, -0.5, 2.0);  // drive 2 has direction -1
  const std::vector<CanFrame> s = rig.sync();
  const CanFrame* t = find(s, 0x189);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->len, 12);  // 10 bytes padded to the next CAN FD length
  EXPECT_TRUE(t->flags & hal::can::kFrameFd);
  EXPECT_TRUE(t->flags & hal::can::kFrameBrs);
  const double per_rad = 131072.0 * 100.0 / kTwoPi;
  EXPECT_EQ(static_cast<std::int32_t>(le32(*t, 2)), static_cast<std::int32_t>(std::lround(0.5 * per_rad)));
  EXPECT_EQ(static_cast<std::int32_t>(le32(*t, 6)), static_cast<std::int32_t>(std::lround(-2.0 * per_rad)));
}

// ---- CiA 402 power state machine ----------------------------------------------------------------
// 0x605A = 0 (disable drive function): the quick stop from operation enabled goes straight to
// switch on disabled at that SYNC, zero torque, counted; enable operation then does nothing
// (no transition 16 out of switch on disabled). The reset value 6 holds quick stop active.
TEST(DriveEmulatorStateMachine, QuickStopOptionZeroDisablesTheDriveAtOnce) {
  Rig rig;
  EXPECT_EQ(rig.emu.quick_stop_option(0), 6);
  expect_written(rig.write(kNode1, 0x6060, 0, 10, 1));
  expect_written(rig.write(kNode1, 0x605A, 0, 0, 2));
  EXPECT_EQ(rig.emu.quick_stop_option(0), 0);
  rig.start_all();
  for (const std::uint16_t cw : {0x06, 0x07, 0x0F}) {
    rig.rpdo(kNode1, cw, 500);
    rig.sync();
  }
  ASSERT_EQ(rig.emu.drive_state(0), DriveState::kOperationEnabled);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 500);
  rig.rpdo(kNode1, 0x02, 500);
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 0);
  EXPECT_EQ(rig.emu.quick_stops(0), 1u);
  rig.rpdo(kNode1, 0x0F, 500);
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
}

TEST(DriveEmulatorStateMachine, EnableQuickStopDisableAndTorqueOnlyWhenEnabled) {
  Rig rig;
  expect_written(rig.write(kNode1, 0x6060, 0, 10, 1));
  rig.start_all();
  auto state_in_tpdo = [&](const std::vector<CanFrame>& s) {
    const CanFrame* t = find(s, 0x180u + kNode1);
    return t ? le16(*t, 0) : -1;
  };
  rig.rpdo(kNode1, 0x0F, 500);  // enable operation from switch on disabled: no transition
  std::vector<CanFrame> s = rig.sync();
  EXPECT_EQ(state_in_tpdo(s) & 0x4F, 0x40);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 0);
  rig.rpdo(kNode1, 0x06, 500);
  s = rig.sync();
  EXPECT_EQ(state_in_tpdo(s) & 0x6F, 0x21);  // ready to switch on
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
  rig.rpdo(kNode1, 0x07, 500);
  s = rig.sync();
  EXPECT_EQ(state_in_tpdo(s) & 0x6F, 0x23);  // switched on
  EXPECT_TRUE(state_in_tpdo(s) & 0x10);      // voltage enabled
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
  rig.rpdo(kNode1, 0x0F, 500);
  s = rig.sync();
  EXPECT_EQ(state_in_tpdo(s) & 0x6F, 0x27);  // operation enabled
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 500);
  const CanFrame* t2 = find(s, 0x280u + kNode1);  // TPDO2: velocity + torque actual
  ASSERT_NE(t2, nullptr);
  EXPECT_EQ(le16(*t2, 4), 500);
  // Quick stop: zero torque at once, held in quick stop active; enable operation resumes (16).
  rig.rpdo(kNode1, 0x02, 500);
  s = rig.sync();
  EXPECT_EQ(state_in_tpdo(s) & 0x6F, 0x07);
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
  rig.rpdo(kNode1, 0x0F, 400);
  s = rig.sync();
  EXPECT_EQ(state_in_tpdo(s) & 0x6F, 0x27);
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 400);
  // Disable operation -> switched on; shutdown -> ready; disable voltage -> switch on disabled.
  rig.rpdo(kNode1, 0x07, 400);
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchedOn);
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
  rig.rpdo(kNode1, 0x06, 0);
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kReadyToSwitchOn);
  rig.rpdo(kNode1, 0x00, 0);
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);
  // Without mode 10 an enabled drive gives no torque.
  expect_written(rig.write(kNode1, 0x6060, 0, 0, 1));
  for (int cw : {0x06, 0x07, 0x0F}) {
    rig.rpdo(kNode1, cw, 300);
    rig.sync();
  }
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kOperationEnabled);
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);
}

TEST(DriveEmulatorStateMachine, TorqueLimitIsCountedAndFlagged) {
  Rig rig;
  expect_written(rig.write(kNode1, 0x6060, 0, 10, 1));
  expect_written(rig.write(kNode1, 0x6072, 0, 1000, 2));
  rig.start_all();
  for (int cw : {0x06, 0x07, 0x0F}) {
    rig.rpdo(kNode1, cw, 1500);
    rig.sync();
  }
  const std::vector<CanFrame> s = rig.sync();
  EXPECT_EQ(rig.emu.torque_actual_permille(0), 1000);
  const CanFrame* t = find(s, 0x180u + kNode1);
  ASSERT_NE(t, nullptr);
  EXPECT_TRUE(le16(*t, 0) & 0x0800);  // internal limit active
  EXPECT_EQ(rig.emu.counters(0).torque_limited_syncs, 2u);
}

// ---- injectable faults ---------------------------------------------------------------------------
void enable(Rig& rig, std::uint8_t node) {
  for (int cw : {0x06, 0x07, 0x0F}) {
    rig.rpdo(node, cw, 0);
    rig.sync();
  }
}

TEST(DriveEmulatorFaults, FaultGoesThroughFaultReactionAndResetIsRefusedWhileTheCausePersists) {
  Rig rig;
  expect_written(rig.write(kNode1, 0x6060, 0, 10, 1));
  rig.start_all();
  enable(rig, kNode1);
  rig.rpdo(kNode1, 0x0F, 700);
  rig.sync();
  ASSERT_EQ(rig.emu.torque_actual_permille(0), 700);
  rig.emu.fault(0, sim::can::emcy::kOverCurrent, 5);
  EXPECT_EQ(rig.emu.applied_torque(0), 0.0);  // the fault reaction cuts the torque at once
  std::vector<CanFrame> s = rig.sync();
  ASSERT_GE(s.size(), 1u);
  EXPECT_EQ(s[0].id, 0x080u + kNode1);  // EMCY first (queued at the fault)
  EXPECT_EQ(le16(s[0], 0), 0x2310);
  EXPECT_EQ(s[0].data[2] & 0x01, 0x01);  // error register: generic error
  const CanFrame* t = find(s, 0x180u + kNode1);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(le16(*t, 0) & 0x4F, 0x0F);  // fault reaction active
  s = rig.sync();
  EXPECT_EQ(le16(*find(s, 0x180u + kNode1), 0) & 0x4F, 0x08);  // fault
  // Fault reset (rising edge of bit 7) at the 3rd SYNC, the cause persists for 5: refused.
  rig.rpdo(kNode1, 0x80, 0);
  rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kFault);
  EXPECT_EQ(rig.emu.fault_resets_refused(0), 1u);
  rig.rpdo(kNode1, 0x80, 0);  // bit 7 held high: no edge, nothing happens
  rig.sync();
  EXPECT_EQ(rig.emu.fault_resets_refused(0), 1u);
  rig.rpdo(kNode1, 0x00, 0);
  rig.sync();
  rig.rpdo(kNode1, 0x80, 0);  // a new edge after the cause cleared
  s = rig.sync();
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);
  const CanFrame* reset = find(s, 0x080u + kNode1);
  ASSERT_NE(reset, nullptr);
  EXPECT_EQ(le16(*reset, 0), 0x0000);  // EMCY error reset
  EXPECT_EQ(reset->data[2], 0);
  EXPECT_EQ(rig.emu.faults(0), 1u);
}

TEST(DriveEmulatorFaults, SilenceStopsTpdosForKSyncsOrForever) {
  Rig rig;
  rig.start_all();
  rig.emu.silence(0, 3);
  for (int k = 0; k < 3; ++k) {
    const std::vector<CanFrame> s = rig.sync();
    EXPECT_EQ(count(s, 0x180u + kNode1) + count(s, 0x280u + kNode1), 0) << k;
    EXPECT_EQ(count(s, 0x180u + kNode2), 1) << k;  // the other drive is not affected
  }
  EXPECT_EQ(count(rig.sync(), 0x180u + kNode1), 1);
  rig.emu.silence(1, sim::can::kForever);
  for (int k = 0; k < 50; ++k) EXPECT_EQ(count(rig.sync(), 0x180u + kNode2), 0);
  EXPECT_EQ(rig.emu.counters(0).tpdos_suppressed, 6u);
  EXPECT_EQ(rig.emu.counters(1).tpdos_suppressed, 100u);
}

TEST(DriveEmulatorFaults, EmcyWarningHeartbeatAndHeartbeatStop) {
  Rig rig;
  expect_written(rig.write(kNode1, 0x1017, 0, 10, 2));  // 10 ms
  rig.start_all();
  rig.emu.emcy(0, sim::can::emcy::kTemperatureWarning);
  std::vector<CanFrame> s = rig.sync();
  const CanFrame* e = find(s, 0x080u + kNode1);
  ASSERT_NE(e, nullptr);
  EXPECT_EQ(le16(*e, 0), 0x4210);
  EXPECT_TRUE(le16(*find(s, 0x180u + kNode1), 0) & 0x80);  // statusword warning bit
  EXPECT_EQ(rig.emu.drive_state(0), DriveState::kSwitchOnDisabled);  // a warning is no fault

  // Heartbeat at the producer period: 100 ms of 1 ms polls -> 10 beats, state operational.
  int beats = 0;
  for (int k = 0; k < 100; ++k) {
    rig.now_us += 1000;
    rig.emu.poll(rig.now_us);
    for (const CanFrame& f : rig.take()) {
      if (f.id != 0x700u + kNode1) continue;
      ++beats;
      EXPECT_EQ(f.len, 1);
      EXPECT_EQ(f.data[0], 0x05);
    }
  }
  EXPECT_EQ(beats, 10);
  rig.emu.stop_heartbeat(0, 50);
  beats = 0;
  for (int k = 0; k < 100; ++k) {
    rig.now_us += 1000;
    rig.emu.poll(rig.now_us);
    for (const CanFrame& f : rig.take()) beats += f.id == 0x700u + kNode1 ? 1 : 0;
  }
  EXPECT_EQ(beats, 5);  // silent for 50 ms, then back at 10 ms
  EXPECT_EQ(count(rig.take(), 0x700u + kNode2), 0);  // node 9 has no producer time
}

TEST(DriveEmulatorFaults, GarbageFramesHaveTheWrongLengthOrAnUnknownId) {
  Rig rig;
  rig.start_all();
  rig.emu.garbage(0);
  const std::vector<CanFrame> s = rig.exchange({});
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].id, 0x180u + kNode1);
  EXPECT_EQ(s[0].len, 5);  // TPDO1 maps 6 bytes
  EXPECT_EQ(s[1].id, 0x100u + kNode1);
  EXPECT_EQ(s[1].len, 8);
}

TEST(DriveEmulatorFaults, LateFramesAreHeldBackByTheDelay) {
  Rig rig;
  rig.start_all();
  rig.emu.late(0, 2, 1500);  // the next 2 SYNCs' TPDOs of node 5 leave 1.5 ms late
  std::vector<CanFrame> s = rig.sync();  // t = 1 ms
  EXPECT_EQ(count(s, 0x180u + kNode1), 0);
  EXPECT_EQ(count(s, 0x180u + kNode2), 1);
  s = rig.sync();  // t = 2 ms: nothing due yet (due 2.5 ms)
  EXPECT_EQ(count(s, 0x180u + kNode1), 0);
  rig.now_us += 500;
  s = rig.exchange({});  // t = 2.5 ms: the first SYNC's two TPDOs
  EXPECT_EQ(count(s, 0x180u + kNode1), 1);
  EXPECT_EQ(count(s, 0x280u + kNode1), 1);
  s = rig.sync();  // t = 3.5 ms: the second held set and this SYNC's on-time set
  EXPECT_EQ(count(s, 0x180u + kNode1), 2);
  EXPECT_EQ(rig.emu.counters(0).tpdos_delayed, 4u);
}

// ---- robustness ------------------------------------------------------------------------------------
TEST(DriveEmulatorRobustness, MalformedAndForeignFramesAreCountedAndIgnored) {
  Rig rig;
  rig.start_all();
  CanFrame err;
  err.id = 0x40;
  err.flags = hal::can::kFrameError;
  EXPECT_TRUE(rig.exchange({frame(0x000, {0x01}),                 // NMT of 1 byte
                            frame(0x080, {1, 2}),                  // SYNC of 2 bytes
                            frame(0x605, {0x40, 0x41, 0x60, 0}),   // SDO of 4 bytes
                            frame(0x7E5, {1, 2, 3}),               // LSS: not ours
                            frame(0x185, {1, 2, 3, 4, 5, 6}),      // a TPDO id: not for a drive
                            err})
                  .empty());
  const auto& b = rig.emu.bus_counters(0);
  EXPECT_EQ(b.rx_malformed, 2u);
  EXPECT_EQ(b.rx_ignored, 2u);
  EXPECT_EQ(b.rx_error_frames, 1u);
  EXPECT_EQ(rig.emu.counters(0).sdo_ignored, 1u);
  EXPECT_EQ(b.syncs, 0u);
}

TEST(DriveEmulatorRobustness, SendBackPressureKeepsFramesInOrderForTheNextPoll) {
  Rig rig;
  rig.start_all();
  rig.drives.fail_next_sends(1, hal::can::CanIoStatus::kNoBuffers);
  EXPECT_TRUE(rig.sync().empty());  // ENOBUFS: nothing went out
  EXPECT_EQ(rig.emu.pending_outbox(0), 4);
  const std::vector<CanFrame> s = rig.exchange({});
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0].id, 0x180u + kNode1);
  EXPECT_EQ(s[3].id, 0x280u + kNode2);
  EXPECT_EQ(rig.emu.bus_counters(0).tx_retries, 1u);
  EXPECT_EQ(rig.emu.bus_counters(0).tx_dropped, 0u);
}

TEST(DriveEmulatorRobustness, ConfigurationErrorsAreValues) {
  Bus bus;
  Endpoint ep;
  bus.attach(ep);
  Endpoint* buses[] = {&ep};
  Emulator emu;
  Emulator::Config c;
  c.drive[0].node_id = 3;
  c.drive[1].node_id = 3;
  // The error's detail is "drives[<bad drive>]: <what>", what = to_string(DriveConfigError).
  const auto bad_drive = [](int bad, sim::can::DriveConfigError why) { return "drives[" + std::to_string(bad) + "]: " + to_string(why); };
  nldo::Error<sim::can::EmulatorError> e = emu.configure(c, buses, 1);
  EXPECT_EQ(e.code, sim::can::EmulatorError::kBadDrive);
  EXPECT_EQ(e.detail.c_str(), bad_drive(1, sim::can::DriveConfigError::kDuplicateNodeId));
  c.drive[1].node_id = 4;
  c.drive[1].bus = 1;
  e = emu.configure(c, buses, 1);
  EXPECT_EQ(e.code, sim::can::EmulatorError::kBadDrive);
  EXPECT_EQ(e.detail.c_str(), bad_drive(1, sim::can::DriveConfigError::kBadBus));
  c.drive[1].bus = 0;
  c.drive[0].gear_ratio = 0.0;
  e = emu.configure(c, buses, 1);
  EXPECT_EQ(e.code, sim::can::EmulatorError::kBadDrive);
  EXPECT_EQ(e.detail.c_str(), bad_drive(0, sim::can::DriveConfigError::kBadGear));
  c.drive[0].gear_ratio = 10.0;
  c.fd = true;
  ep.set_fd_enabled(false);
  EXPECT_EQ(emu.configure(c, buses, 1).code, sim::can::EmulatorError::kNoFdOnBus);
  EXPECT_EQ(emu.poll(0), 0);  // not configured: does nothing
}

// Two buses: the SYNC on each bus serves its drives; the plant hook runs once per period.
TEST(DriveEmulatorRobustness, TwoBusesOnePlantStepPerPeriod) {
  Bus bus0, bus1;
  Endpoint m0, d0, m1, d1;
  bus0.attach(m0);
  bus0.attach(d0);
  bus1.attach(m1);
  bus1.attach(d1);
  Emulator emu;
  Emulator::Config c;
  c.drive[0].node_id = 1;
  c.drive[1].node_id = 1;  // the same node id is fine on another bus
  c.drive[1].bus = 1;
  Endpoint* buses[] = {&d0, &d1};
  ASSERT_EQ(emu.configure(c, buses, 2).code, sim::can::EmulatorError::kNone);
  emu.power_on();
  const CanFrame start = frame(0x000, {0x01, 0}), sync = frame(0x080, {});
  m0.send(&start, 1);
  m1.send(&start, 1);
  int hooks = 0;
  auto hook = [&](Emulator&) { ++hooks; };
  emu.poll(0, hook);
  for (int k = 0; k < 10; ++k) {
    m1.send(&sync, 1);  // bus 1 first on odd periods
    m0.send(&sync, 1);
    emu.poll(static_cast<std::uint64_t>(k) * 1000, hook);
  }
  EXPECT_EQ(hooks, 10);
  EXPECT_EQ(emu.periods(), 10u);
  EXPECT_EQ(emu.counters(0).tpdos_sent, 20u);
  EXPECT_EQ(emu.counters(1).tpdos_sent, 20u);
  EXPECT_EQ(m0.pending(), 1 + 20);  // one boot-up + 10 x 2 TPDOs
  EXPECT_EQ(m1.pending(), 1 + 20);
}

// The unit chain (drive_config.hpp) against the formulas written out here.
TEST(DriveScaling, IncrementsAndPerMilleMatchTheUnitChain) {
  sim::can::DriveConfig c;
  c.encoder_increments_per_rev = 4096;
  c.gear_ratio = 50;
  c.rated_torque_mnm = 640;
  c.direction = -1;
  c.offset = 0.1;
  const sim::can::DriveScaling s(c);
  std::int32_t p = 0;
  ASSERT_TRUE(s.position_counts(1.1, p));
  EXPECT_EQ(p, -static_cast<std::int32_t>(std::lround(1.0 * 50 * 4096 / kTwoPi)));
  EXPECT_NEAR(s.joint_position(p), 1.1, s.position_lsb() / 2 + 1e-15);
  EXPECT_NEAR(s.joint_torque(1000), -0.640 * 50, 1e-12);  // rated motor torque through 50:1
  sim::can::DriveConfig screw;
  screw.lead_m_per_rev = 0.02;
  screw.gear_ratio = 1;
  screw.rated_torque_mnm = 320;
  screw.encoder_increments_per_rev = 131072;
  const sim::can::DriveScaling ss(screw);
  ASSERT_TRUE(ss.position_counts(0.01, p));
  EXPECT_EQ(p, 65536);  // half a screw revolution
  EXPECT_NEAR(ss.joint_torque(1000), 0.320 * kTwoPi / 0.02, 1e-9);  // F = 2 pi tau / lead
  EXPECT_FALSE(ss.position_counts(1e6, p));  // beyond i32: refused, not wrapped
  EXPECT_FALSE(ss.position_counts(std::nan(""), p));
}

}  // namespace
}  // namespace nldo::test
