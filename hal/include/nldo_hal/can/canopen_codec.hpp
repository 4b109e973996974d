// Pure encoders/decoders of the CANopen services the CiA 402 master uses: NMT, SYNC, SDO
// expedited client (download / upload / abort), EMCY and heartbeat. No state, no allocation,
// freestanding; every decoder validates the length and reports a malformed frame as a value.
#pragma once

#include <cstdint>

#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/canopen.hpp"

namespace nldo::hal::can::canopen {

// ---- NMT and SYNC ------------------------------------------------------------------------------
constexpr CanFrame nmt_frame(NmtCommand command, std::uint8_t node) {
  CanFrame f;
  f.id = kCobNmt;
  f.len = 2;
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

// SYNC without the optional counter byte (CiA 301: counter only if 0x1019 is set).
constexpr CanFrame sync_frame() {
  CanFrame f;
  f.id = kCobSync;
  f.len = 0;
  return f;
}

// ---- Heartbeat -----------------------------------------------------------------------------------
struct Heartbeat {
  bool valid = false;  // exactly one data byte, a known NMT state
  NmtState state = NmtState::kBootUp;
};

constexpr bool is_known_nmt_state(std::uint8_t b) {
  return b == 0x00 || b == 0x04 || b == 0x05 || b == 0x7F;
}

constexpr Heartbeat decode_heartbeat(const CanFrame& f) {
  Heartbeat h;
  if (f.len != 1 || (f.flags & (kFrameRtr | kFrameFd | kFrameError)) != 0) return h;
  // Bit 7 is the toggle bit of node guarding; heartbeats send it as 0.
  const std::uint8_t b = static_cast<std::uint8_t>(f.data[0] & 0x7Fu);
  if (!is_known_nmt_state(b)) return h;
  h.valid = true;
  h.state = static_cast<NmtState>(b);
  return h;
}

constexpr CanFrame heartbeat_frame(std::uint8_t node, NmtState state) {
  CanFrame f;
  f.id = kCobHeartbeatBase + node;
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

// ---- EMCY ----------------------------------------------------------------------------------------
struct Emcy {
  bool valid = false;             // 8 data bytes
  std::uint16_t error_code = 0;   // 0x0000 = error reset / no error
  std::uint8_t error_register = 0;
  std::uint8_t vendor[5] = {};
};

constexpr Emcy decode_emcy(const CanFrame& f) {
  Emcy e;
  if (f.len != 8 || (f.flags & (kFrameRtr | kFrameError)) != 0) return e;
  e.valid = true;
  e.error_code = get_u16(f.data);
  e.error_register = f.data[2];
  for (int i = 0; i < 5; ++i) e.vendor[i] = f.data[3 + i];
  return e;
}

constexpr CanFrame emcy_frame(std::uint8_t node, std::uint16_t code, std::uint8_t error_register) {
  CanFrame f;
  f.id = kCobEmcyBase + node;
  f.len = 8;
  put_u16(f.data, code);
  f.data[2] = error_register;
  return f;
}

// The class of an EMCY error code (CiA 301 table 21, high byte), for the application's text.
constexpr const char* emcy_class_text(std::uint16_t code) {
  switch (code >> 8) {
    case 0x00: return "error reset or no error";
    case 0x10: return "generic error";
    case 0x20: case 0x21: case 0x22: case 0x23: return "current";
    case 0x30: case 0x31: case 0x32: case 0x33: return "voltage";
    case 0x40: case 0x41: case 0x42: return "temperature";
    case 0x50: return "device hardware";
    case 0x60: case 0x61: case 0x62: case 0x63: return "device software";
    case 0x70: case 0x71: case 0x73: return "additional modules / motor / sensor";
    case 0x80: case 0x81: case 0x82: case 0x84: case 0x86: case 0x87: case 0x88: case 0x89: return "monitoring / communication / control";
    case 0x90: return "external error";
    case 0xF0: return "additional functions";
    case 0xFF: return "device specific";
    default: return "unknown class";
  }
}

// ---- SDO expedited client --------------------------------------------------------------------------
// Requests are always 8 bytes (CiA 301). Sizes 1, 2 or 4 bytes; anything else is refused by the
// caller (segmented transfer is not needed for the objects of a CST set-up).
constexpr bool is_expedited_size(int size) { return size == 1 || size == 2 || size == 4; }

constexpr void put_multiplexer(std::uint8_t* d, std::uint16_t index, std::uint8_t sub) {
  put_u16(d + 1, index);
  d[3] = sub;
}

constexpr CanFrame sdo_download_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                                        std::uint32_t value, int size) {
  CanFrame f;
  f.id = kCobSdoRxBase + node;
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(sdo::kCcsDownloadInitiate | sdo::expedited_size_bits(size) |
                                        sdo::kExpedited | sdo::kSizeIndicated);
  put_multiplexer(f.data, index, sub);
  put_u32(f.data + 4, value);
  for (int i = size; i < 4; ++i) f.data[4 + i] = 0;  // unused bytes are 0
  return f;
}

constexpr CanFrame sdo_upload_request(std::uint8_t node, std::uint16_t index, std::uint8_t sub) {
  CanFrame f;
  f.id = kCobSdoRxBase + node;
  f.len = 8;
  f.data[0] = sdo::kCcsUploadInitiate;
  put_multiplexer(f.data, index, sub);
  return f;
}

// An abort from the client (cob 0x600 + node) or the server (0x580 + node).
constexpr CanFrame sdo_abort_frame(std::uint32_t cob_id, std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  CanFrame f;
  f.id = cob_id;
  f.len = 8;
  f.data[0] = sdo::kCsAbort;
  put_multiplexer(f.data, index, sub);
  put_u32(f.data + 4, code);
  return f;
}

enum class SdoReply : std::uint8_t {
  kDownloadConfirmed,  // server confirmed a write
  kUploadData,         // server answered a read (expedited): value, size
  kAbort,              // server aborted: abort_code
  kOtherObject,        // a well-formed reply about another index/sub (a late reply): ignore
  kMalformed,          // wrong length, segmented reply, unknown specifier
};

struct SdoResponse {
  SdoReply kind = SdoReply::kMalformed;
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  std::uint32_t value = 0;  // kUploadData: little-endian value, size bytes
  int size = 0;
  std::uint32_t abort_code = 0;
};

// Decodes a server reply (cob 0x580 + node) to a request for (index, sub).
constexpr SdoResponse decode_sdo_response(const CanFrame& f, std::uint16_t index, std::uint8_t sub) {
  SdoResponse r;
  if (f.len != 8 || (f.flags & (kFrameRtr | kFrameError | kFrameFd)) != 0) return r;
  r.index = get_u16(f.data + 1);
  r.sub = f.data[3];
  const std::uint8_t cs = static_cast<std::uint8_t>(f.data[0] & 0xE0u);
  const bool same = r.index == index && r.sub == sub;
  if (cs == sdo::kCsAbort) {
    r.abort_code = get_u32(f.data + 4);
    r.kind = same ? SdoReply::kAbort : SdoReply::kOtherObject;
    return r;
  }
  if (cs == sdo::kScsDownloadInitiate) {
    r.kind = same ? SdoReply::kDownloadConfirmed : SdoReply::kOtherObject;
    return r;
  }
  if (cs == sdo::kScsUploadInitiate) {
    if ((f.data[0] & sdo::kExpedited) == 0) return r;  // segmented upload: not supported here
    r.size = (f.data[0] & sdo::kSizeIndicated) ? sdo::expedited_size(f.data[0]) : 4;
    std::uint32_t v = get_u32(f.data + 4);
    if (r.size < 4) v &= (1u << (8 * r.size)) - 1u;
    r.value = v;
    r.kind = same ? SdoReply::kUploadData : SdoReply::kOtherObject;
    return r;
  }
  return r;
}

}  // namespace nldo::hal::can::canopen
