// Controller error frames as the transports deliver them (CanFrame with kFrameError): the id
// carries the error class bits and data[] the details, with the values of linux/can/error.h
// (restated here so the master decodes them without kernel headers, e.g. on a bare-metal port).
#pragma once

#include <cstdint>

#include "nldo_hal/can/can_frame.hpp"

namespace nldo::hal::can::error_frame {

// Error classes (id bits).
inline constexpr std::uint32_t kTxTimeout = 0x001;
inline constexpr std::uint32_t kLostArbitration = 0x002;
inline constexpr std::uint32_t kController = 0x004;   // details in data[1]
inline constexpr std::uint32_t kProtocol = 0x008;     // data[2], data[3]
inline constexpr std::uint32_t kTransceiver = 0x010;  // data[4]
inline constexpr std::uint32_t kNoAck = 0x020;
inline constexpr std::uint32_t kBusOff = 0x040;
inline constexpr std::uint32_t kBusError = 0x080;
inline constexpr std::uint32_t kRestarted = 0x100;    // controller restarted after bus-off
inline constexpr std::uint32_t kAllClasses = 0x1FF;

// data[1] of a controller-problem frame.
inline constexpr std::uint8_t kCtrlRxOverflow = 0x01;
inline constexpr std::uint8_t kCtrlTxOverflow = 0x02;
inline constexpr std::uint8_t kCtrlRxWarning = 0x04;
inline constexpr std::uint8_t kCtrlTxWarning = 0x08;
inline constexpr std::uint8_t kCtrlRxPassive = 0x10;
inline constexpr std::uint8_t kCtrlTxPassive = 0x20;
inline constexpr std::uint8_t kCtrlActive = 0x40;  // back to error active

constexpr CanFrame make(std::uint32_t classes, std::uint8_t ctrl = 0) {
  CanFrame f;
  f.id = classes;
  f.len = 8;
  f.flags = kFrameError;
  f.data[1] = ctrl;
  return f;
}

}  // namespace nldo::hal::can::error_frame
