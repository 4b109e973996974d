// One CAN or CAN FD frame as the CAN backends, the drive emulator and the transports exchange
// it. Independent of linux/can.h so that frame encoding/decoding and the protocol state
// machines are testable (and usable on a bare-metal CAN peripheral) without kernel CAN; the
// SocketCAN transport converts to struct can_frame / canfd_frame at the socket.
#pragma once

#include <cstdint>

namespace nldo::hal::can {

enum CanFrameFlag : std::uint8_t {
  kFrameFd = 1u << 0,        // CAN FD frame (up to 64 data bytes)
  kFrameBrs = 1u << 1,       // CAN FD bit-rate switch (data phase at the data bit rate)
  kFrameRtr = 1u << 2,       // classic remote transmission request
  kFrameExtended = 1u << 3,  // 29-bit identifier
  kFrameError = 1u << 4,     // an error frame from the controller (id = CAN_ERR_* class bits)
};

inline constexpr std::uint8_t kClassicMaxLen = 8;
inline constexpr std::uint8_t kFdMaxLen = 64;

struct CanFrame {
  std::uint32_t id = 0;   // 11-bit (or 29-bit with kFrameExtended) identifier
  std::uint8_t len = 0;   // data length in bytes: 0..8 classic, 0..8,12,16,20,24,32,48,64 FD
  std::uint8_t flags = 0; // CanFrameFlag bits
  std::uint8_t data[kFdMaxLen] = {};
};

// CAN FD allows only these payload lengths; the DLC codes 9..15 map to 12..64 bytes.
constexpr bool is_valid_fd_length(std::uint8_t len) {
  return len <= 8 || len == 12 || len == 16 || len == 20 || len == 24 || len == 32 || len == 48 ||
         len == 64;
}

// The smallest valid CAN FD payload length >= len (padding a PDO to a legal FD size); 0 when
// len > 64.
constexpr std::uint8_t fd_padded_length(std::uint8_t len) {
  constexpr std::uint8_t sizes[] = {12, 16, 20, 24, 32, 48, 64};
  if (len <= 8) return len;
  for (std::uint8_t s : sizes)
    if (len <= s) return s;
  return 0;
}

constexpr bool is_well_formed(const CanFrame& f) {
  if (f.flags & kFrameError) return true;  // error frames carry controller-defined data
  const std::uint32_t id_max = (f.flags & kFrameExtended) ? 0x1FFFFFFFu : 0x7FFu;
  if (f.id > id_max) return false;
  if (f.flags & kFrameFd) return is_valid_fd_length(f.len) && !(f.flags & kFrameRtr);
  return f.len <= kClassicMaxLen && !(f.flags & kFrameBrs);
}

// Little-endian field access (CANopen data is little-endian), bounds given by the caller.
constexpr std::uint16_t get_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
constexpr std::uint32_t get_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
constexpr std::int16_t get_i16(const std::uint8_t* p) { return static_cast<std::int16_t>(get_u16(p)); }
constexpr std::int32_t get_i32(const std::uint8_t* p) { return static_cast<std::int32_t>(get_u32(p)); }
constexpr void put_u16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
constexpr void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
constexpr void put_i16(std::uint8_t* p, std::int16_t v) { put_u16(p, static_cast<std::uint16_t>(v)); }
constexpr void put_i32(std::uint8_t* p, std::int32_t v) { put_u32(p, static_cast<std::uint32_t>(v)); }

}  // namespace nldo::hal::can
