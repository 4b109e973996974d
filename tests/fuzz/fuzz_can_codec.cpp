// The CANopen / CiA 402 codecs and the SDO client (docs/robustness.md).
// Part 1, stateless, on every frame of the input: the decoders (heartbeat, EMCY, SDO reply,
// statusword, frame shape) against a decoder written here from CiA 301 / 402 as docs/can.md
// summarises them, and every encoder round trip (NMT, SYNC, heartbeat, EMCY, SDO download /
// upload / abort, little-endian fields, FD length padding, torque encoding limits).
// Part 2, the SDO client: one expedited read or write through Cia402Setup over a scripted
// transport that delivers the input's frames as the server's side. The request must be the
// documented one, and the outcome must follow from the first reply about the same object:
// confirmed / uploaded value -> ok, abort -> kDeviceFault with the abort counted, none ->
// kTimeout with the timeout counted and the client's abort frame sent.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_master_link.hpp"
#include "nldo_hal/can/canopen.hpp"
#include "nldo_hal/can/canopen_codec.hpp"
#include "nldo_hal/can/cia402.hpp"
#include "nldo_hal/can/cia402_setup.hpp"
#include "nldo_hal/can/drive_scaling.hpp"

#include "fuzz_reader.hpp"

namespace nldo::hal::can {
namespace {

[[noreturn]] void violated(const char* what, long a = 0, long b = 0) {
  std::fprintf(stderr, "fuzz_can_codec: property violated: %s (%ld, %ld)\n", what, a, b);
  std::fflush(stderr);
  __builtin_trap();
}

using nldo::fuzz::Reader;

CanFrame read_frame(Reader& in) {
  CanFrame f;
  f.flags = static_cast<std::uint8_t>(in.u8() & 0x1F);
  const std::uint16_t id = in.u16();
  // Mostly the SDO server's COB-ID of node 1 (0x581), else anything 11-bit (or 29-bit).
  f.id = (id & 0x8000u) ? (id & 0x7FFu) : 0x581u;
  if (f.flags & kFrameExtended) f.id |= static_cast<std::uint32_t>(id & 0x7FFFu) << 11;
  const std::uint8_t len = in.u8();
  f.len = (len & 0x80) ? static_cast<std::uint8_t>(len % 65) : 8;
  for (int k = 0; k < 8; ++k) f.data[k] = in.u8();
  return f;
}

// ---- part 1 ------------------------------------------------------------------------------------
std::uint32_t le32(const std::uint8_t* d) {
  return d[0] | (d[1] << 8) | (d[2] << 16) | (static_cast<std::uint32_t>(d[3]) << 24);
}

void check_stateless(const CanFrame& f, std::uint32_t x) {
  // Heartbeat: exactly one byte, no RTR / FD / error, a known state (toggle bit ignored).
  const canopen::Heartbeat h = canopen::decode_heartbeat(f);
  const std::uint8_t st = f.data[0] & 0x7F;
  const bool hb_ok = f.len == 1 && !(f.flags & (kFrameRtr | kFrameFd | kFrameError)) &&
                     (st == 0 || st == 4 || st == 5 || st == 0x7F);
  if (h.valid != hb_ok || (hb_ok && static_cast<std::uint8_t>(h.state) != st))
    violated("decode_heartbeat", f.len, f.data[0]);
  // EMCY: eight bytes, no RTR / error.
  const canopen::Emcy e = canopen::decode_emcy(f);
  const bool emcy_ok = f.len == 8 && !(f.flags & (kFrameRtr | kFrameError));
  if (e.valid != emcy_ok) violated("decode_emcy validity", f.len, f.flags);
  if (emcy_ok && (e.error_code != (f.data[0] | (f.data[1] << 8)) || e.error_register != f.data[2] ||
                  std::memcmp(e.vendor, f.data + 3, 5) != 0))
    violated("decode_emcy fields");
  // SDO reply to (index, sub) = (x & 0xFFFF, x >> 16 & 0xFF).
  const std::uint16_t index = static_cast<std::uint16_t>(x);
  const std::uint8_t sub = static_cast<std::uint8_t>(x >> 16);
  const canopen::SdoResponse r = canopen::decode_sdo_response(f, index, sub);
  const bool shape = f.len == 8 && !(f.flags & (kFrameRtr | kFrameError | kFrameFd));
  const std::uint8_t cs = f.data[0] & 0xE0;
  const bool same = (f.data[1] | (f.data[2] << 8)) == index && f.data[3] == sub;
  canopen::SdoReply want = canopen::SdoReply::kMalformed;
  if (shape && (cs == 0x80 || cs == 0x60 || (cs == 0x40 && (f.data[0] & 0x02))))
    want = !same ? canopen::SdoReply::kOtherObject
                 : (cs == 0x80 ? canopen::SdoReply::kAbort
                               : (cs == 0x60 ? canopen::SdoReply::kDownloadConfirmed
                                             : canopen::SdoReply::kUploadData));
  if (r.kind != want)
    violated("decode_sdo_response kind", static_cast<long>(r.kind), static_cast<long>(want));
  if (want == canopen::SdoReply::kAbort && r.abort_code != le32(f.data + 4)) violated("abort code");
  if (want == canopen::SdoReply::kUploadData) {
    const int size = (f.data[0] & 0x01) ? 4 - ((f.data[0] >> 2) & 3) : 4;
    const std::uint32_t mask = size == 4 ? 0xFFFFFFFFu : ((1u << (8 * size)) - 1u);
    if (r.size != size || r.value != (le32(f.data + 4) & mask))
      violated("upload value", r.size, size);
  }
  // Frame shape.
  const bool fd_len = f.len <= 8 || f.len == 12 || f.len == 16 || f.len == 20 || f.len == 24 ||
                      f.len == 32 || f.len == 48 || f.len == 64;
  if (is_valid_fd_length(f.len) != fd_len) violated("is_valid_fd_length", f.len);
  const std::uint8_t padded = fd_padded_length(f.len);
  if (padded < f.len || !is_valid_fd_length(padded)) violated("fd_padded_length", f.len, padded);
  for (std::uint8_t l = f.len; l < padded; ++l)
    if (is_valid_fd_length(l)) violated("fd_padded_length not minimal", f.len, padded);
  bool wf = true;
  if (!(f.flags & kFrameError)) {
    if (f.id > ((f.flags & kFrameExtended) ? 0x1FFFFFFFu : 0x7FFu))
      wf = false;
    else if (f.flags & kFrameFd)
      wf = fd_len && !(f.flags & kFrameRtr);
    else
      wf = f.len <= 8 && !(f.flags & kFrameBrs);
  }
  if (is_well_formed(f) != wf) violated("is_well_formed", f.len, f.flags);
  // Statusword: a decoded state re-encodes to a word that decodes the same; the canonical words
  // of every state decode to it.
  const std::uint16_t sw = static_cast<std::uint16_t>(x >> 8);
  const cia402::DriveState ds = cia402::decode_statusword(sw);
  if (ds != cia402::DriveState::kUnknown &&
      cia402::decode_statusword(cia402::statusword_of(ds)) != ds)
    violated("statusword", sw);
  if (cia402::to_string(ds) == nullptr || canopen::sdo::abort_text(x) == nullptr ||
      canopen::emcy_class_text(static_cast<std::uint16_t>(x)) == nullptr)
    violated("null text");
}

void check_encoders(std::uint32_t x, std::uint32_t y) {
  const std::uint8_t node = static_cast<std::uint8_t>(1 + (x % 127));
  const std::uint16_t index = static_cast<std::uint16_t>(y);
  const std::uint8_t sub = static_cast<std::uint8_t>(y >> 16);
  // Heartbeat and EMCY round trips.
  constexpr canopen::NmtState kStates[] = {canopen::NmtState::kBootUp, canopen::NmtState::kStopped,
                                           canopen::NmtState::kOperational,
                                           canopen::NmtState::kPreOperational};
  const canopen::NmtState s = kStates[x >> 30];
  const canopen::Heartbeat h = canopen::decode_heartbeat(canopen::heartbeat_frame(node, s));
  if (!h.valid || h.state != s) violated("heartbeat round trip");
  const canopen::Emcy e = canopen::decode_emcy(canopen::emcy_frame(node, index, sub));
  if (!e.valid || e.error_code != index || e.error_register != sub) violated("emcy round trip");
  const CanFrame nmt = canopen::nmt_frame(canopen::NmtCommand::kStart, node);
  if (nmt.id != 0 || nmt.len != 2 || nmt.data[0] != 1 || nmt.data[1] != node) violated("nmt frame");
  if (canopen::sync_frame().id != 0x80 || canopen::sync_frame().len != 0) violated("sync frame");
  // SDO download request: ccs 1, expedited, size indicated, n = 4 - size, unused bytes zero.
  constexpr int kSizes[] = {1, 2, 4};
  const int size = kSizes[(x >> 8) % 3];
  const CanFrame dl = canopen::sdo_download_request(node, index, sub, y, size);
  const std::uint32_t mask = size == 4 ? 0xFFFFFFFFu : ((1u << (8 * size)) - 1u);
  if (dl.id != 0x600u + node || dl.len != 8 || dl.data[0] != (0x20 | ((4 - size) << 2) | 0x03) ||
      (dl.data[1] | (dl.data[2] << 8)) != index || dl.data[3] != sub ||
      le32(dl.data + 4) != (y & mask))
    violated("sdo download request", size, static_cast<long>(y));
  const CanFrame ul = canopen::sdo_upload_request(node, index, sub);
  if (ul.id != 0x600u + node || ul.len != 8 || ul.data[0] != 0x40 || le32(ul.data + 4) != 0)
    violated("sdo upload request");
  const CanFrame ab = canopen::sdo_abort_frame(0x580u + node, index, sub, x);
  const canopen::SdoResponse ar = canopen::decode_sdo_response(ab, index, sub);
  if (ar.kind != canopen::SdoReply::kAbort || ar.abort_code != x) violated("abort round trip");
  // A server's expedited upload reply of `size` bytes decodes to the value.
  CanFrame up = ab;
  up.data[0] = static_cast<std::uint8_t>(0x40 | ((4 - size) << 2) | 0x03);
  put_u32(up.data + 4, y);
  const canopen::SdoResponse u = canopen::decode_sdo_response(up, index, sub);
  if (u.kind != canopen::SdoReply::kUploadData || u.size != size || u.value != (y & mask))
    violated("upload round trip");
  // Little-endian fields.
  std::uint8_t buf[4];
  put_u32(buf, x);
  if (get_u32(buf) != x || get_i32(buf) != static_cast<std::int32_t>(x) ||
      get_u16(buf) != static_cast<std::uint16_t>(x))
    violated("le fields");
  put_i16(buf, static_cast<std::int16_t>(y));
  if (get_i16(buf) != static_cast<std::int16_t>(y)) violated("i16 field");
}

// The torque encoding: never above the i16 range or the joint limit, flags as documented.
void check_torque(std::uint32_t x, std::uint32_t y, std::uint64_t bits) {
  CanDriveConfig d;
  d.gear_ratio = 1.0 + (x & 0xFF) / 4.0;
  d.rated_torque_mnm = 1 + (x >> 8) % 50000;
  d.direction = (x >> 31) ? -1 : 1;
  d.torque_limit = (y & 1) ? 0.0 : (y >> 1) / 1024.0;
  if (x & 0x40000000u) {
    d.type = DriveJointType::kPrismatic;
    d.lead_m_per_rev = 0.001 * (1 + (y >> 24));
  }
  const DriveScaling s = make_scaling(d);
  double t;
  std::memcpy(&t, &bits, sizeof t);
  if (!std::isfinite(t)) return;  // the backend rejects non-finite commands before encoding
  const TorqueEncoding enc = torque_to_permille(s, t);
  const bool limited = d.torque_limit > 0.0 && std::fabs(t) > d.torque_limit;
  if (enc.limited != limited) violated("torque limited flag");
  const double used = limited ? std::copysign(d.torque_limit, t) : t;
  const double pm = std::nearbyint(used * s.permille_per_joint_unit);
  const bool sat = pm > 32767.0 || pm < -32768.0;
  if (enc.saturated != sat) violated("torque saturated flag");
  if (!sat && enc.permille != static_cast<std::int16_t>(pm))
    violated("torque encoding", enc.permille, static_cast<long>(pm));
  if (d.torque_limit > 0.0 &&
      std::fabs(static_cast<double>(enc.permille)) >
          std::nearbyint(d.torque_limit * std::fabs(s.permille_per_joint_unit)))
    violated("torque above the limit", enc.permille);
}

// ---- part 2: the SDO client --------------------------------------------------------------------
struct ScriptClock {
  std::uint64_t* now;
  std::uint64_t now_us() const noexcept { return *now; }
};

struct ScriptTransport {
  std::uint64_t* now = nullptr;
  CanFrame replies[32];
  int count = 0, next = 0, per_receive = 1;
  CanFrame sent[8];
  int sent_count = 0;

  CanIoResult send(const CanFrame* frames, int n) noexcept {
    for (int i = 0; i < n; ++i)
      if (sent_count < 8) sent[sent_count++] = frames[i];
    return {n, CanIoStatus::kOk, 0};
  }
  CanIoResult receive(CanFrame* frames, int capacity) noexcept {
    CanIoResult r;
    while (r.frames < capacity && r.frames < per_receive && next < count)
      frames[r.frames++] = replies[next++];
    if (r.frames == 0) r.status = CanIoStatus::kWouldBlock;
    return r;
  }
  // The script's frames all arrive within the timeout; after them, time runs out.
  bool wait_readable(std::uint32_t timeout_us) noexcept {
    if (next < count) return true;
    *now += timeout_us == 0 ? 1 : timeout_us;
    return false;
  }
  bool fd_enabled() const noexcept { return false; }
};

using Link = CanMasterLink<1, double, ScriptTransport, ScriptClock>;

void check_sdo_client(Reader& in) {
  const std::uint8_t mode = in.u8();
  const bool write = mode & 1;
  const std::uint16_t index = in.u16();
  const std::uint8_t sub = in.u8();
  const std::uint32_t value = in.u32();
  constexpr int kSizes[] = {1, 2, 4};
  const int size = kSizes[(mode >> 1) % 3];
  std::uint64_t now = 0;
  ScriptTransport t;
  t.now = &now;
  t.per_receive = 1 + ((mode >> 3) & 3);
  while (!in.empty() && t.count < 32) t.replies[t.count++] = read_frame(in);

  CanMasterConfig c;
  c.interface_count = 1;
  std::strcpy(c.interfaces[0].name, "fuzz0");
  c.drive_count = 1;
  c.drives[0].node_id = 1;
  ScriptTransport* tl[1] = {&t};
  Link link(c, tl, 1, ScriptClock{&now});
  link.build_routes();
  if (!resolve_pdos(c.pdos, false, link.pdo[0]).ok()) violated("default PDO set does not resolve");
  link.drives[0] = CanDriveRecord{};
  link.drives[0].cfg = c.drives[0];
  Cia402Setup<Link> setup(link);

  std::uint32_t read_value = 0xDEADBEEF;
  const Error<HalStatus> r = write ? setup.sdo_write(0, {index, sub}, SdoValue{value, size})
                                   : setup.sdo_read(0, {index, sub}, read_value);

  // The request on the wire.
  if (t.sent_count < 1) violated("no SDO request sent");
  const CanFrame& q = t.sent[0];
  const CanFrame want_q = write ? canopen::sdo_download_request(1, index, sub, value, size)
                                : canopen::sdo_upload_request(1, index, sub);
  if (q.id != want_q.id || q.len != 8 || std::memcmp(q.data, want_q.data, 8) != 0)
    violated("SDO request frame");

  // The expected outcome: the first reply about (index, sub) from node 1's server COB-ID.
  int outcome = 0;  // 0 none, 1 confirmed, 2 upload, 3 abort
  std::uint32_t got = 0, abort_code = 0;
  for (int i = 0; i < t.count && outcome == 0; ++i) {
    const CanFrame& f = t.replies[i];
    if ((f.flags & (kFrameError | kFrameExtended | kFrameRtr)) || f.id != 0x581 || f.len != 8 ||
        (f.flags & kFrameFd))
      continue;
    if ((f.data[1] | (f.data[2] << 8)) != index || f.data[3] != sub) continue;
    const std::uint8_t cs = f.data[0] & 0xE0;
    if (cs == 0x80) {
      outcome = 3;
      abort_code = le32(f.data + 4);
    } else if (cs == 0x60) {
      outcome = 1;
    } else if (cs == 0x40 && (f.data[0] & 0x02)) {
      outcome = 2;
      const int sz = (f.data[0] & 0x01) ? 4 - ((f.data[0] >> 2) & 3) : 4;
      got = le32(f.data + 4) & (sz == 4 ? 0xFFFFFFFFu : ((1u << (8 * sz)) - 1u));
    }
  }
  if (outcome == 0) {
    if (r.code != HalStatus::kTimeout || link.can.sdo_timeouts != 1)
      violated("SDO timeout", static_cast<long>(r.code));
    const CanFrame& a = t.sent[t.sent_count - 1];
    if (t.sent_count < 2 || a.id != 0x601 || a.data[0] != 0x80 ||
        le32(a.data + 4) != canopen::sdo::kAbortTimeout)
      violated("no client abort after the timeout", t.sent_count);
  } else if (outcome == 3) {
    if (r.code != HalStatus::kDeviceFault || link.can.sdo_aborts != 1 ||
        setup.sdo_abort_code() != abort_code)
      violated("SDO abort", static_cast<long>(r.code));
  } else if ((outcome == 1) == write) {
    if (!r.ok()) violated("SDO transfer failed", static_cast<long>(r.code));
    if (!write && read_value != got)
      violated("SDO read value", static_cast<long>(read_value), static_cast<long>(got));
  } else if (r.code != HalStatus::kDeviceFault) {
    violated("SDO reply of the wrong kind accepted", static_cast<long>(r.code));
  }
  if (!r.ok() && r.detail.c_str()[0] == '\0') violated("error without a detail");
  if (link.can.sdo_requests != 1) violated("sdo_requests", link.can.sdo_requests);
}

}  // namespace
}  // namespace nldo::hal::can

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace nldo::hal::can;
  Reader in{data, size};
  const std::uint32_t x = in.u32(), y = in.u32();
  std::uint64_t bits = in.u32();
  bits |= static_cast<std::uint64_t>(in.u32()) << 32;
  check_encoders(x, y);
  check_torque(x, y, bits);
  Reader frames = in;
  while (!frames.empty()) check_stateless(read_frame(frames), x ^ frames.u32());
  check_sdo_client(in);
  return 0;
}
