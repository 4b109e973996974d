// A scripted CiA 402 drive for the master's unit tests: the other end of a LoopbackBus (or of
// a SocketCAN socket in the vcan VM check), with the fault injections the tests need.
//
// Why the master's tests do not use the drive emulator (host_sim/.../drive_emulator.hpp):
//   - independence: this drive packs and parses every frame with its own byte handling (from
//     the mapping it was SENT), so the master's codec (canopen_codec.hpp, which the emulator
//     shares) is not checked against itself;
//   - faults the emulator has no switch for: no boot-up after reset communication, a silent
//     SDO server, an SDO abort on a chosen index, a drive that refuses to enable.
// The emulator is tested by the closed loop (tests/can_emulator) against the same master.
// What it implements (CiA 301/402 as summarised in docs/can.md):
//   - NMT (reset communication -> boot-up, start), heartbeat producer (0x1017)
//   - SDO expedited server over a small object table; refuses to change a PDO mapping while
//     the PDO is valid and aborts on request
//   - RPDOs latched and applied on SYNC (type 255: on reception); TPDOs packed from their mapping on SYNC
//   - the power state machine (shutdown, switch on, enable operation, quick stop, disable
//     voltage, fault reset on the rising edge of bit 7)
#pragma once

#include <atomic>
#include <cstdint>

#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/loopback_bus.hpp"

namespace nldo::hal::can::test {

using Bus = LoopbackBus<256, 8>;

// Ep: the drive's own transport (a LoopbackBus endpoint, or a SocketCanTransport in the VM).
template <class Ep>
struct FakeDriveT {
  using DS = cia402::DriveState;
  std::uint8_t node = 1;
  bool fd = false;
  Ep ep;

  // Object dictionary (the parts the master touches).
  std::uint32_t rated_torque_mnm = 1270;
  std::int8_t mode = 0;
  std::uint16_t heartbeat_ms = 0;
  struct Pdo {
    std::uint32_t cob = 0x80000000u;
    std::uint8_t transmission = 0xFF;
    std::uint8_t count = 0;
    std::uint32_t entries[8] = {};
  };
  Pdo rpdo[4], tpdo[4];

  // Process data.
  DS state = DS::kSwitchOnDisabled;
  std::uint16_t controlword = 0, latched_cw = 0;
  std::int16_t torque_permille = 0, latched_torque = 0;
  std::int32_t position = 0, velocity = 0;
  bool operational = false;
  std::uint32_t syncs = 0, rpdos = 0, tpdos_sent = 0, sdo_aborts_received = 0, rpdo_length_errors = 0;
  std::uint32_t quick_stops_seen = 0;  // SYNCs that applied a quick stop controlword

  // Injections.
  bool boots = true;            // answers reset communication with a boot-up
  bool answers_sdo = true;
  std::int16_t quick_stop_option = 6;  // 0x605A (the master writes it at configure())
  std::uint16_t abort_index = 0;  // SDO download to this index is aborted
  std::uint32_t abort_code = 0x06090030;
  std::atomic<bool> silent{false};  // no TPDOs (atomic: the VM test sets it from another thread)
  bool heartbeat_silent = false;
  bool refuses_enable = false;  // stays in switched on
  bool fault_persists = false;  // fault reset does not clear the fault
  std::uint64_t next_heartbeat_us = 0;

  template <class B>
  void attach(B& bus) {
    bus.attach(ep);
  }

  void send(const CanFrame& f) { ep.send(&f, 1); }
  void emcy(std::uint16_t code, std::uint8_t reg = 0x01) {
    CanFrame f;
    f.id = 0x80u + node;
    f.len = 8;
    put_u16(f.data, code);
    f.data[2] = reg;
    send(f);
  }
  void enter_fault(bool with_emcy, std::uint16_t code = 0x2310) {
    state = DS::kFault;
    if (with_emcy) emcy(code);
  }

  void process(std::uint64_t now_us) {
    CanFrame f[64];
    for (;;) {
      const int n = ep.receive(f, 64).frames;
      for (int i = 0; i < n; ++i) handle(f[i]);
      if (n < 64) break;
    }
    if (operational_or_preop_ && heartbeat_ms != 0 && !heartbeat_silent && now_us >= next_heartbeat_us) {
      CanFrame h;
      h.id = 0x700u + node;
      h.len = 1;
      h.data[0] = operational ? 0x05 : 0x7F;
      send(h);
      next_heartbeat_us = now_us + 1000u * heartbeat_ms;
    }
  }

  std::uint16_t statusword() const { return cia402::statusword_of(state); }

 private:
  bool operational_or_preop_ = false;

  void handle(const CanFrame& f) {
    if (f.id == 0x000 && f.len == 2 && (f.data[1] == 0 || f.data[1] == node)) return nmt(f.data[0]);
    if (f.id == 0x080 && f.len == 0) return sync();
    if (f.id == 0x600u + node) return sdo(f);
    for (auto& p : rpdo)
      if ((p.cob & 0x80000000u) == 0 && f.id == (p.cob & 0x7FFu) && operational) return receive_rpdo(p, f);
  }

  void nmt(std::uint8_t cmd) {
    if (cmd == 0x82 || cmd == 0x81) {
      if (!boots) return;
      for (int p = 0; p < 4; ++p) {  // defaults of a typical drive: RPDO1/TPDO1 valid
        rpdo[p] = Pdo{};
        tpdo[p] = Pdo{};
        rpdo[p].cob = (p == 0 ? 0u : 0x80000000u) | (0x200u + 0x100u * p + node);
        tpdo[p].cob = (p == 0 ? 0u : 0x80000000u) | (0x180u + 0x100u * p + node);
      }
      operational = false;
      operational_or_preop_ = true;
      CanFrame b;
      b.id = 0x700u + node;
      b.len = 1;
      b.data[0] = 0x00;
      send(b);
    } else if (cmd == 0x01) {
      operational = true;
    } else if (cmd == 0x80) {
      operational = false;
    }
  }

  void sdo_reply(std::uint8_t cs, std::uint16_t index, std::uint8_t sub, std::uint32_t value) {
    CanFrame r;
    r.id = 0x580u + node;
    r.len = 8;
    r.data[0] = cs;
    put_u16(r.data + 1, index);
    r.data[3] = sub;
    put_u32(r.data + 4, value);
    send(r);
  }

  void sdo(const CanFrame& f) {
    if (f.len != 8) return;
    const std::uint8_t cs = f.data[0] & 0xE0;
    const std::uint16_t index = get_u16(f.data + 1);
    const std::uint8_t sub = f.data[3];
    const std::uint32_t value = get_u32(f.data + 4);
    if (cs == 0x80) {  // abort from the client
      ++sdo_aborts_received;
      return;
    }
    if (!answers_sdo) return;
    if (cs == 0x40) {  // upload
      if (index == 0x6076 && sub == 0) return sdo_reply(0x43, index, sub, rated_torque_mnm);
      if (index == 0x6041 && sub == 0) return sdo_reply(0x4B, index, sub, statusword());
      return sdo_reply(0x80, index, sub, 0x06020000);
    }
    if (cs != 0x20 || (f.data[0] & 0x03) != 0x03) return sdo_reply(0x80, index, sub, 0x05040001);
    if (index == abort_index) return sdo_reply(0x80, index, sub, abort_code);
    const bool rx_comm = index >= 0x1400 && index < 0x1404, rx_map = index >= 0x1600 && index < 0x1604;
    const bool tx_comm = index >= 0x1800 && index < 0x1804, tx_map = index >= 0x1A00 && index < 0x1A04;
    if (index == 0x6060 && sub == 0) {
      mode = static_cast<std::int8_t>(value);
    } else if (index == 0x605A && sub == 0) {
      quick_stop_option = static_cast<std::int16_t>(value);
    } else if (index == 0x1017 && sub == 0) {
      heartbeat_ms = static_cast<std::uint16_t>(value);
    } else if (rx_comm || tx_comm) {
      Pdo& p = rx_comm ? rpdo[index & 3] : tpdo[index & 3];
      if (sub == 1) p.cob = value;
      else if (sub == 2) p.transmission = static_cast<std::uint8_t>(value);
      else return sdo_reply(0x80, index, sub, 0x06090011);
    } else if (rx_map || tx_map) {
      Pdo& p = rx_map ? rpdo[index & 3] : tpdo[index & 3];
      if ((p.cob & 0x80000000u) == 0) return sdo_reply(0x80, index, sub, 0x08000022);  // CiA 301: PDO must be invalid
      if (sub == 0) {
        if (value > 8) return sdo_reply(0x80, index, sub, 0x06040042);
        p.count = static_cast<std::uint8_t>(value);
      } else if (sub <= 8) {
        p.entries[sub - 1] = value;
      } else {
        return sdo_reply(0x80, index, sub, 0x06090011);
      }
    } else {
      return sdo_reply(0x80, index, sub, 0x06020000);
    }
    sdo_reply(0x60, index, sub, 0);
  }

  void receive_rpdo(const Pdo& p, const CanFrame& f) {
    int bits = 0;
    for (int e = 0; e < p.count; ++e) bits += p.entries[e] & 0xFF;
    if (f.len * 8 < bits) {  // CiA 301: too short -> EMCY 0x8210, not processed
      ++rpdo_length_errors;
      emcy(0x8210, 0x11);
      return;
    }
    int off = 0;
    for (int e = 0; e < p.count; ++e) {
      const std::uint16_t index = static_cast<std::uint16_t>(p.entries[e] >> 16);
      const int b = static_cast<int>(p.entries[e] & 0xFF);
      if (index == 0x6040) latched_cw = get_u16(f.data + off);
      if (index == 0x6071) latched_torque = get_i16(f.data + off);
      off += b / 8;  // dummies (0x0005..0x0007) just skip
    }
    ++rpdos;
    if (p.transmission >= 254) act_on_rpdo();  // event-driven: on reception, not at SYNC
  }

  void act_on_rpdo() {
    apply_controlword(latched_cw);
    if ((controlword & 0x87) == 0x02) ++quick_stops_seen;
    torque_permille = state == DS::kOperationEnabled ? latched_torque : 0;
  }

  void apply_controlword(std::uint16_t cw) {
    const bool edge = (cw & 0x80) && !(controlword & 0x80);
    controlword = cw;
    if (state == DS::kFault) {
      if (edge && !fault_persists) state = DS::kSwitchOnDisabled;
      return;
    }
    if ((cw & 0x02) == 0) {  // disable voltage
      state = DS::kSwitchOnDisabled;
      return;
    }
    if ((cw & 0x07) == 0x02) {  // quick stop
      // option code 0: disable drive function, straight to switch on disabled (a stop cat. 0)
      if (state == DS::kOperationEnabled) state = quick_stop_option == 0 ? DS::kSwitchOnDisabled : DS::kQuickStopActive;
      else if (state != DS::kQuickStopActive) state = DS::kSwitchOnDisabled;
      return;
    }
    switch (state) {
      case DS::kSwitchOnDisabled:
        if ((cw & 0x87) == 0x06) state = DS::kReadyToSwitchOn;
        break;
      case DS::kReadyToSwitchOn:
        if ((cw & 0x8F) == 0x07 || (cw & 0x8F) == 0x0F) state = DS::kSwitchedOn;
        break;
      case DS::kSwitchedOn:
        if ((cw & 0x8F) == 0x0F && !refuses_enable) state = DS::kOperationEnabled;
        if ((cw & 0x87) == 0x06) state = DS::kReadyToSwitchOn;
        break;
      case DS::kOperationEnabled:
        if ((cw & 0x8F) == 0x07) state = DS::kSwitchedOn;
        if ((cw & 0x87) == 0x06) state = DS::kReadyToSwitchOn;
        break;
      case DS::kQuickStopActive:
        state = DS::kSwitchOnDisabled;  // the quick stop ramp is over by the next SYNC
        break;
      default: break;
    }
  }

  void sync() {
    ++syncs;
    if (!operational) return;
    if (rpdo[0].transmission <= 240) act_on_rpdo();  // synchronous RPDOs: latched until this SYNC
    if (silent) return;
    for (const Pdo& p : tpdo) {
      if ((p.cob & 0x80000000u) != 0 || p.transmission != 1) continue;
      CanFrame t;
      t.id = p.cob & 0x7FFu;
      int off = 0;
      for (int e = 0; e < p.count; ++e) {
        const std::uint16_t index = static_cast<std::uint16_t>(p.entries[e] >> 16);
        if (index == 0x6041) put_u16(t.data + off, statusword());
        if (index == 0x6064) put_i32(t.data + off, position);
        if (index == 0x606C) put_i32(t.data + off, velocity);
        off += static_cast<int>(p.entries[e] & 0xFF) / 8;
      }
      t.len = static_cast<std::uint8_t>(off);
      if (fd) {
        t.len = fd_padded_length(t.len);
        t.flags = kFrameFd | kFrameBrs;
      }
      send(t);
      ++tpdos_sent;
    }
  }
};

using FakeDrive = FakeDriveT<Bus::Endpoint>;

}  // namespace nldo::hal::can::test
