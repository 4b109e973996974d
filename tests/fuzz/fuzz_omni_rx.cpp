// OmniBackend under arbitrary receive packets (docs/robustness.md): a scripted transport (the
// seam of omni_transport.hpp) answers the discovery as one Omni and delivers the input's
// packets: plausible ones (counter + 1, small encoder steps, any buttons / dock / gimbal
// values), arbitrary ones (any length 0..64 and bytes, any counter, any encoder), repeats,
// gaps; with bus resets, receive and transmit errors, time passing, configure(), enable(),
// cycles with arbitrary torques (NaN and Inf included), disable(), reset_fault(); for N = 3
// and N = 2 (joint 2 locked).
// Properties, on every packet the backend transmits and after every call:
//  1. the packet is well formed (decode_tx: DAC 0..0xFFE, i.e. within +-2047 counts of zero,
//     the must-be-zero words zero); motors on only while enabled with no fault latched; motors
//     off means every DAC at 0x7FF; for N = 2 motor 2 always at 0x7FF;
//  2. a fault latched by read() was preceded by the safe packet (DAC 0x7FF, motors off) as the
//     last packet sent, and is counted (HalCounters::faults, faults_by_kind);
//  3. a kOk sample has finite angles and velocities; a non-finite command is refused with
//     kMalformedInput and the safe packet.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "nldo_hal/omni/omni_backend.hpp"
#include "nldo_hal/omni/omni_protocol.hpp"

#include "fuzz_reader.hpp"

namespace nldo::hal::omni {
namespace {

[[noreturn]] void violated(const char* what, long a = 0, long b = 0) {
  std::fprintf(stderr, "fuzz_omni_rx: property violated: %s (%ld, %ld)\n", what, a, b);
  std::fflush(stderr);
  __builtin_trap();
}

struct Packet {
  std::uint8_t bytes[kRxMaxPacketBytes + 8];
  std::size_t len;
};

// What the transmit check needs to know about the backend at the moment of a transmit.
struct Watch {
  bool (*motors_allowed)(const void*) = nullptr;
  const void* backend = nullptr;
  int dof = 3;
};

struct ScriptTransport {
  std::uint64_t now = 0;
  bool open_ok = true, bus_reset = false;
  OmniIo next_receive_error = OmniIo::kOk;
  int fail_transmits = 0;
  Packet queue[32];
  int head = 0, count = 0;
  TxPacket last_sent{};  // the last packet the backend tried to transmit (failed ones too)
  bool sent_any = false;
  Watch watch;

  OmniIo open(int) { return open_ok ? OmniIo::kOk : OmniIo::kNoPort; }
  void close() noexcept {}
  int node_count() const { return 2; }
  std::uint16_t local_node() const { return 0xFFC0; }
  OmniIo read_quadlet(std::uint16_t node, std::uint64_t addr, std::uint32_t& v) {
    if (node != 0xFFC1) return OmniIo::kIoError;
    if (addr == kConfigRomVendorQuadlet)
      v = kSensableCompanyId << 8;
    else if (addr == kIdRegister)
      v = kIdRegisterValue;
    else if (addr == kSerialRegister)
      v = 0x80000001u;
    else
      return OmniIo::kIoError;
    return OmniIo::kOk;
  }
  OmniIo write_bytes(std::uint16_t, std::uint64_t, const std::uint8_t*, std::size_t len) {
    return len >= 1 && len <= 4 ? OmniIo::kOk : OmniIo::kBadArgument;
  }
  OmniIo allocate_channel(int& c) {
    static int next = 0;
    c = (next++) % 62;
    return OmniIo::kOk;
  }
  void free_channel(int) noexcept {}
  OmniIo start_iso(int, int) { return OmniIo::kOk; }
  void stop_iso() noexcept {}
  OmniIo receive(std::uint8_t* buf, std::size_t cap, std::size_t& len,
                 std::uint32_t timeout_us) noexcept {
    if (next_receive_error != OmniIo::kOk) {
      const OmniIo e = next_receive_error;
      next_receive_error = OmniIo::kOk;
      return e;
    }
    if (count == 0) {
      now += timeout_us;
      return OmniIo::kTimeout;
    }
    const Packet& p = queue[head];
    head = (head + 1) % 32;
    --count;
    if (p.len > cap) {
      len = cap;
      std::memcpy(buf, p.bytes, cap);
      return OmniIo::kBufferTooSmall;
    }
    std::memcpy(buf, p.bytes, p.len);
    len = p.len;
    return OmniIo::kOk;
  }
  OmniIo transmit(const std::uint8_t* data, std::size_t len) noexcept {
    TxPacket p;
    if (!decode_tx(data, len, p)) violated("malformed packet transmitted", static_cast<long>(len));
    if (p.motors_on() && !watch.motors_allowed(watch.backend))
      violated("motors on while disabled or faulted");
    if (!p.motors_on())
      for (int m = 0; m < kMotors; ++m)
        if (p.dac[m] != kDacZero) violated("torque with the motors off", m, p.dac[m]);
    if (watch.dof == 2 && p.dac[1] != kDacZero) violated("torque on the locked motor 2", p.dac[1]);
    last_sent = p;
    sent_any = true;
    if (fail_transmits > 0) {
      --fail_transmits;
      return OmniIo::kIoError;
    }
    return OmniIo::kOk;
  }
  bool take_bus_reset() noexcept {
    const bool r = bus_reset;
    bus_reset = false;
    return r;
  }
  std::uint64_t now_us() const noexcept { return now; }

  void push(const Packet& p) {
    if (count == 32) return;
    queue[(head + count) % 32] = p;
    ++count;
  }
};

using nldo::fuzz::Reader;

template <int N>
void run(Reader in, std::uint8_t head) {
  using Backend = OmniBackend<ScriptTransport, double, N>;
  ScriptTransport t;
  OmniCalibration cal;
  cal.torque_calibrated = (head & 0x10) == 0;
  for (int m = 0; m < 3; ++m) {
    cal.motor[m].nm_per_count = 2.2e-4 * (1 + ((head >> 5) & 3));
    cal.motor[m].sign = ((head >> m) & 1) ? -1 : 1;
  }
  OmniBackendConfig cfg;
  cfg.velocity_window = 1 + (head >> 7) * 3;
  Backend b(t, cfg, cal);
  t.watch.backend = &b;
  t.watch.dof = N;
  t.watch.motors_allowed = [](const void* p) {
    const Backend& be = *static_cast<const Backend*>(p);
    return be.enabled() && be.fault() == OmniFault::kNone;
  };
  // The plausible packet stream: the device's state as the script moves it.
  RxPacket model;
  model.status = 0x07;  // buttons released, not docked
  int steps = 0;
  while (!in.empty() && steps++ < 300) {
    const std::uint8_t op = in.u8();
    switch (op % 13) {
      case 0:
      case 1:
      case 2: {  // a plausible packet: counter + 1 (or a small gap), small encoder steps
        const std::uint8_t k = in.u8();
        model.counter += 1u + ((k & 0x80) ? (k & 7) : 0);
        for (int m = 0; m < kMotors; ++m)
          model.encoder[m] =
              static_cast<std::int16_t>(model.encoder[m] + static_cast<std::int8_t>(in.u8()));
        model.status = static_cast<std::uint8_t>((k & 0x07) | (model.status & 0xF8));
        for (int i = 0; i < 3; ++i) {
          model.pot_a[i] = in.u16();
          model.pot_b[i] = static_cast<std::uint16_t>(~model.pot_a[i]);
        }
        ++model.packet_number;
        Packet p;
        std::uint8_t bytes[kRxPacketBytes];
        encode_rx(model, bytes);
        std::memcpy(p.bytes, bytes, kRxPacketBytes);
        p.len = kRxPacketBytes;
        t.push(p);
        break;
      }
      case 3: {  // an arbitrary packet: any length up to 72 (beyond the 64-byte buffer), any bytes
        Packet p;
        p.len = in.u8() % (sizeof p.bytes + 1);
        for (std::size_t i = 0; i < p.len; ++i) p.bytes[i] = in.u8();
        t.push(p);
        break;
      }
      case 4: {  // the model's fields set outright (encoder jumps, counter wrap, any status)
        const std::uint8_t k = in.u8();
        if (k & 1) model.counter = static_cast<std::uint32_t>(in.u16()) * 0x10001u;
        if (k & 2) model.encoder[(k >> 2) % 3] = static_cast<std::int16_t>(in.u16());
        if (k & 0x20) model.status = in.u8();
        break;
      }
      case 5: b.configure(); break;
      case 6: b.enable(); break;
      case 7:
      case 8: {  // one cycle
        typename Backend::State s;
        typename Backend::Command c;
        bool finite = true;
        for (int j = 0; j < N; ++j) {
          const std::int16_t raw = static_cast<std::int16_t>(in.u16());
          c.torque(j) =
              raw == INT16_MIN ? std::nan("") : (raw == INT16_MAX ? -HUGE_VAL : raw / 8192.0);
          finite = finite && std::isfinite(c.torque(j));
        }
        c.enable_mask = in.u8();
        const OmniFault before = b.fault();
        const std::uint32_t faults_before = b.counters().faults;
        const HalStatus r = b.read(s);
        if (b.fault() != OmniFault::kNone && before == OmniFault::kNone) {
          const TxPacket safe = safe_tx_packet();
          if (!t.sent_any || t.last_sent.motors_on() ||
              std::memcmp(t.last_sent.dac, safe.dac, sizeof safe.dac) != 0)
            violated("fault without the safe packet first", static_cast<long>(b.fault()));
          if (b.counters().faults != faults_before + 1 ||
              b.omni_counters().faults_by_kind[static_cast<int>(b.fault())] == 0)
            violated("fault not counted", static_cast<long>(b.fault()));
        }
        if (b.fault() != OmniFault::kNone && r == HalStatus::kOk)
          violated("read() kOk with a fault latched");
        if (r == HalStatus::kOk)
          for (int j = 0; j < N; ++j)
            if (!std::isfinite(s.q(j)) || !std::isfinite(s.qd(j))) violated("non-finite sample", j);
        const HalStatus w = b.write(c);
        if (b.configured() && !finite) {
          if (w != HalStatus::kMalformedInput)
            violated("non-finite command accepted", static_cast<long>(w));
          if (t.last_sent.motors_on()) violated("no safe packet after a non-finite command");
        }
        t.now += 1000;
        break;
      }
      case 9: {
        const bool faulted = b.fault() != OmniFault::kNone;
        const HalStatus r = b.reset_fault();
        if (faulted && b.enabled()) violated("reset_fault() re-enabled", static_cast<long>(r));
        break;
      }
      case 10: {  // transport trouble
        const std::uint8_t k = in.u8();
        switch (k % 4) {
          case 0: t.bus_reset = true; break;
          case 1: t.next_receive_error = (k & 4) ? OmniIo::kIoError : OmniIo::kBusReset; break;
          case 2: t.fail_transmits = 1 + (k >> 4); break;
          default: t.open_ok = !t.open_ok; break;
        }
        break;
      }
      case 11: {  // repeat the last plausible packet (stuck data)
        Packet p;
        std::uint8_t bytes[kRxPacketBytes];
        encode_rx(model, bytes);
        std::memcpy(p.bytes, bytes, kRxPacketBytes);
        p.len = kRxPacketBytes;
        for (int k = in.u8() & 7; k >= 0; --k) t.push(p);
        break;
      }
      default: {
        const std::uint8_t k = in.u8();
        if (k & 0x80) b.disable();
        t.now += 50u * (k & 0x7F) * (k & 0x7F);  // up to 0.8 s: the no-data and stuck timeouts
        break;
      }
    }
    if (b.enabled() && b.fault() != OmniFault::kNone) violated("enabled with a fault latched");
    if (b.fault() != OmniFault::kNone && b.counters().faults == 0)
      violated("fault latched but not counted");
  }
}

}  // namespace
}  // namespace nldo::hal::omni

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  nldo::hal::omni::Reader in{data + 1, size - 1};
  if (data[0] & 0x08)
    nldo::hal::omni::run<2>(in, data[0]);
  else
    nldo::hal::omni::run<3>(in, data[0]);
  return 0;
}
