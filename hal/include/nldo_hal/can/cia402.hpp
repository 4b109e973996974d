// CiA 402 (drives and motion control) objects, controlword commands and the statusword state
// decoding used by the master and the drive emulator. The object and state-machine facts are
// summarised in docs/can.md.
#pragma once

#include <cstdint>

namespace nldo::hal::can::cia402 {

// Object indices (sub-index 0).
inline constexpr std::uint16_t kControlword = 0x6040;            // u16
inline constexpr std::uint16_t kStatusword = 0x6041;             // u16
inline constexpr std::uint16_t kQuickStopOptionCode = 0x605A;    // i16
inline constexpr std::uint16_t kModesOfOperation = 0x6060;       // i8
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;  // i8
inline constexpr std::uint16_t kPositionActual = 0x6064;         // i32, increments
inline constexpr std::uint16_t kVelocityActual = 0x606C;         // i32, increments/s
inline constexpr std::uint16_t kTargetTorque = 0x6071;           // i16, per mille of rated torque
inline constexpr std::uint16_t kMaxTorque = 0x6072;              // u16, per mille
inline constexpr std::uint16_t kMotorRatedTorque = 0x6076;       // u32, mN.m
inline constexpr std::uint16_t kTorqueActual = 0x6077;           // i16, per mille

inline constexpr std::int8_t kModeCyclicSynchronousTorque = 10;

// Quick stop option code 0: "disable drive function". The quick stop command then removes the
// power at once (the motor coasts) and the drive goes to switch on disabled: a stop category 0.
// Codes 1..8 run a ramp (slow down, quick stop, current or voltage limit) and end in switch on
// disabled (1..4) or stay in quick stop active (5..8).
inline constexpr std::int16_t kQuickStopDisableDrive = 0;

// Controlword commands (bits 0..3 and 7).
inline constexpr std::uint16_t kCwDisableVoltage = 0x0000;
inline constexpr std::uint16_t kCwQuickStop = 0x0002;
inline constexpr std::uint16_t kCwShutdown = 0x0006;
inline constexpr std::uint16_t kCwSwitchOn = 0x0007;
inline constexpr std::uint16_t kCwEnableOperation = 0x000F;
inline constexpr std::uint16_t kCwFaultReset = 0x0080;  // acts on the rising edge of bit 7

// The power drive state machine, as decoded from the statusword.
enum class DriveState : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  // a statusword matching no state (malformed)
};

constexpr DriveState decode_statusword(std::uint16_t sw) {
  if ((sw & 0x4F) == 0x00) return DriveState::kNotReadyToSwitchOn;
  if ((sw & 0x4F) == 0x40) return DriveState::kSwitchOnDisabled;
  if ((sw & 0x6F) == 0x21) return DriveState::kReadyToSwitchOn;
  if ((sw & 0x6F) == 0x23) return DriveState::kSwitchedOn;
  if ((sw & 0x6F) == 0x27) return DriveState::kOperationEnabled;
  if ((sw & 0x6F) == 0x07) return DriveState::kQuickStopActive;
  if ((sw & 0x4F) == 0x0F) return DriveState::kFaultReactionActive;
  if ((sw & 0x4F) == 0x08) return DriveState::kFault;
  return DriveState::kUnknown;
}

// The statusword value a drive reports in each state (bits 0..6; the emulator adds others).
constexpr std::uint16_t statusword_of(DriveState s) {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn: return 0x0000;
    case DriveState::kSwitchOnDisabled: return 0x0040;
    case DriveState::kReadyToSwitchOn: return 0x0021;
    case DriveState::kSwitchedOn: return 0x0023;
    case DriveState::kOperationEnabled: return 0x0027;
    case DriveState::kQuickStopActive: return 0x0007;
    case DriveState::kFaultReactionActive: return 0x000F;
    case DriveState::kFault: return 0x0008;
    case DriveState::kUnknown: return 0x004F;
  }
  return 0x004F;
}

constexpr const char* to_string(DriveState s) {
  switch (s) {
    case DriveState::kNotReadyToSwitchOn: return "not ready to switch on";
    case DriveState::kSwitchOnDisabled: return "switch on disabled";
    case DriveState::kReadyToSwitchOn: return "ready to switch on";
    case DriveState::kSwitchedOn: return "switched on";
    case DriveState::kOperationEnabled: return "operation enabled";
    case DriveState::kQuickStopActive: return "quick stop active";
    case DriveState::kFaultReactionActive: return "fault reaction active";
    case DriveState::kFault: return "fault";
    case DriveState::kUnknown: return "unknown statusword";
  }
  return "unknown";
}

// Statusword bits beyond the state (CiA 402).
inline constexpr std::uint16_t kSwVoltageEnabled = 1u << 4;
inline constexpr std::uint16_t kSwWarning = 1u << 7;
inline constexpr std::uint16_t kSwRemote = 1u << 9;
inline constexpr std::uint16_t kSwTargetReached = 1u << 10;
inline constexpr std::uint16_t kSwInternalLimit = 1u << 11;

}  // namespace nldo::hal::can::cia402
