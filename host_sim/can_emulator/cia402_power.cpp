// The CiA 402 power state machine of an emulated drive (cia402_power.hpp).
#include "nldo_sim/can/cia402_power.hpp"

namespace nldo::sim::can {

bool PowerStateMachine::on_controlword(std::uint16_t cw) noexcept {
  const bool reset_edge = (cw & 0x80u) != 0 && (last_controlword_ & 0x80u) == 0;
  last_controlword_ = cw;
  const DriveState before = state_;
  switch (state_) {
    case DriveState::kNotReadyToSwitchOn:
    case DriveState::kFaultReactionActive:
    case DriveState::kUnknown:
      break;  // no controlword transition out of these
    case DriveState::kFault:
      if (reset_edge) {
        if (cause_active_) ++fault_resets_refused_;
        else state_ = DriveState::kSwitchOnDisabled;
      }
      break;
    case DriveState::kSwitchOnDisabled:
      if ((cw & 0x87u) == 0x06u) state_ = DriveState::kReadyToSwitchOn;
      break;
    case DriveState::kReadyToSwitchOn:
      if ((cw & 0x82u) == 0x00u || (cw & 0x86u) == 0x02u) state_ = DriveState::kSwitchOnDisabled;
      else if ((cw & 0x8Fu) == 0x07u) state_ = DriveState::kSwitchedOn;
      else if ((cw & 0x8Fu) == 0x0Fu) state_ = DriveState::kOperationEnabled;
      break;
    case DriveState::kSwitchedOn:
      if ((cw & 0x82u) == 0x00u || (cw & 0x86u) == 0x02u) state_ = DriveState::kSwitchOnDisabled;
      else if ((cw & 0x87u) == 0x06u) state_ = DriveState::kReadyToSwitchOn;
      else if ((cw & 0x8Fu) == 0x0Fu) state_ = DriveState::kOperationEnabled;
      break;
    case DriveState::kOperationEnabled:
      if ((cw & 0x82u) == 0x00u) state_ = DriveState::kSwitchOnDisabled;
      else if ((cw & 0x86u) == 0x02u) state_ = quick_stop();
      else if ((cw & 0x87u) == 0x06u) state_ = DriveState::kReadyToSwitchOn;
      else if ((cw & 0x8Fu) == 0x07u) state_ = DriveState::kSwitchedOn;
      break;
    case DriveState::kQuickStopActive:
      if ((cw & 0x82u) == 0x00u) state_ = DriveState::kSwitchOnDisabled;
      else if ((cw & 0x8Fu) == 0x0Fu) state_ = DriveState::kOperationEnabled;
      break;
  }
  return state_ != before;
}

void PowerStateMachine::raise_fault(bool cause_persists) noexcept {
  cause_active_ = cause_persists;
  if (state_ != DriveState::kFault && state_ != DriveState::kFaultReactionActive) {
    state_ = DriveState::kFaultReactionActive;
    ++faults_;
  }
}

std::uint16_t PowerStateMachine::statusword(bool internal_limit, bool warning) const noexcept {
  namespace c4 = hal::can::cia402;
  std::uint16_t sw = c4::statusword_of(state_);
  if (state_ == DriveState::kReadyToSwitchOn || state_ == DriveState::kSwitchedOn ||
      state_ == DriveState::kOperationEnabled || state_ == DriveState::kQuickStopActive)
    sw = static_cast<std::uint16_t>(sw | c4::kSwVoltageEnabled);
  sw = static_cast<std::uint16_t>(sw | c4::kSwRemote);
  if (internal_limit) sw = static_cast<std::uint16_t>(sw | c4::kSwInternalLimit);
  if (warning) sw = static_cast<std::uint16_t>(sw | c4::kSwWarning);
  return sw;
}

}  // namespace nldo::sim::can
