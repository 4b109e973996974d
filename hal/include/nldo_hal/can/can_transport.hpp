// The transport seam of the CAN backends: the few operations a CiA 402 master (or the drive
// emulator) needs from a CAN interface. Two implementations: SocketCAN (raw sockets on a Linux
// interface: vcan0, can0, ...) and the in-memory LoopbackBus (loopback_bus.hpp) used by unit
// tests and the in-process closed loop. The backends are templates over the transport (no
// virtual call in the cycle), so a transport is any type with these members:
//
//   CanIoResult send(const CanFrame* frames, int count) noexcept;
//       Queues frames[0 .. count) in order, non-blocking. Returns how many were queued and,
//       if fewer than count, why it stopped (kWouldBlock / kNoBuffers: TX queue full, the
//       common ENOBUFS of a default txqueuelen of 10; kDown; kError). Never blocks.
//   CanIoResult receive(CanFrame* frames, int capacity) noexcept;
//       Moves up to `capacity` pending frames out, non-blocking, in arrival order; error frames
//       of the controller arrive as frames with kFrameError (id = CAN_ERR_* class bits,
//       data as linux/can/error.h). kWouldBlock with 0 frames means nothing pending.
//   bool wait_readable(std::uint32_t timeout_us) noexcept;
//       Waits until a frame is pending or the timeout passes (poll()); for the emulator and
//       the start-up SDO exchange, never used inside the control cycle.
//   bool fd_enabled() const noexcept;   CAN FD frames can be sent on this interface.
#pragma once

#include <cstdint>
#include <type_traits>
#include <utility>

#include "nldo_hal/can/can_frame.hpp"

namespace nldo::hal::can {

enum class CanIoStatus : std::uint8_t {
  kOk = 0,
  kWouldBlock,  // EAGAIN: nothing to receive, or the socket send buffer is full
  kNoBuffers,   // ENOBUFS: the interface TX queue is full (raise txqueuelen)
  kDown,        // ENETDOWN / ENXIO: the interface is down or gone
  kError,       // any other error (errno in os_errno)
};

constexpr const char* to_string(CanIoStatus s) {
  switch (s) {
    case CanIoStatus::kOk: return "ok";
    case CanIoStatus::kWouldBlock: return "would block";
    case CanIoStatus::kNoBuffers: return "no buffer space (ENOBUFS: raise txqueuelen)";
    case CanIoStatus::kDown: return "interface down";
    case CanIoStatus::kError: return "i/o error";
  }
  return "unknown";
}

struct CanIoResult {
  int frames = 0;                       // frames sent / received by this call
  CanIoStatus status = CanIoStatus::kOk;  // why it stopped early (kOk if it did not)
  int os_errno = 0;                     // errno for kError (0 otherwise)
};

namespace detail {
template <class T, class = void>
struct is_can_transport : std::false_type {};
template <class T>
struct is_can_transport<
    T, std::void_t<decltype(std::declval<T&>().send(std::declval<const CanFrame*>(), 0)),
                   decltype(std::declval<T&>().receive(std::declval<CanFrame*>(), 0)),
                   decltype(std::declval<T&>().wait_readable(std::uint32_t{})),
                   decltype(std::declval<const T&>().fd_enabled())>>
    : std::bool_constant<
          std::is_same_v<decltype(std::declval<T&>().send(std::declval<const CanFrame*>(), 0)), CanIoResult> &&
          std::is_same_v<decltype(std::declval<T&>().receive(std::declval<CanFrame*>(), 0)), CanIoResult> &&
          noexcept(std::declval<T&>().send(std::declval<const CanFrame*>(), 0)) &&
          noexcept(std::declval<T&>().receive(std::declval<CanFrame*>(), 0))> {};
}  // namespace detail

template <class T>
inline constexpr bool is_can_transport_v = detail::is_can_transport<T>::value;

}  // namespace nldo::hal::can
