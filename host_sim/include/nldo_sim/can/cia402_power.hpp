// The CiA 402 power drive state machine of one emulated drive, driven by the controlword
// (0x6040) and by faults. Transitions (CiA 402 numbering):
//   0/1  power on: not ready to switch on -> switch on disabled (automatic)
//   2    switch on disabled  --shutdown (cw & 0x87 == 0x06)-->        ready to switch on
//   3    ready               --switch on (cw & 0x8F == 0x07)-->       switched on
//   3+4  ready               --enable operation (cw & 0x8F == 0x0F)--> operation enabled
//   4    switched on         --enable operation-->                     operation enabled
//   5    operation enabled   --disable operation (0x07)-->             switched on
//   6/8  switched on / op.   --shutdown-->                             ready to switch on
//   7/9/10 ready/op./switched on --disable voltage (cw & 0x82 == 0)--> switch on disabled
//   7    ready / switched on --quick stop (cw & 0x86 == 0x02)-->       switch on disabled
//   11   operation enabled   --quick stop-->                           quick stop active
//   11+12 with quick stop option code 0 (0x605A): straight to switch on disabled
//   12   quick stop active   --disable voltage-->                      switch on disabled
//   16   quick stop active   --enable operation-->                     operation enabled
//   13/14 any               --fault-->  fault reaction active --(next SYNC)--> fault
//   15   fault               --rising edge of bit 7-->                 switch on disabled,
//                                   refused (and counted) while the fault cause persists.
// In torque mode the quick stop and the fault reaction are immediate zero torque. The quick
// stop option code (0x605A) chooses what follows: 0, "disable drive function", passes quick
// stop active at once (transitions 11 and 12 in one step, the power stage off, the motor
// coasting: a stop category 0); any other code holds quick stop active until the controlword
// leaves it (the 5..8 behaviour, which is what makes transition 16 legal; codes 1..4, which
// would end in switch on disabled after their ramp, are not told apart). The reset value is
// kDefaultQuickStopOption (6). Torque flows only in operation enabled.
#pragma once

#include <cstdint>

#include "nldo_hal/can/cia402.hpp"

namespace nldo::sim::can {

class PowerStateMachine {
 public:
  using DriveState = hal::can::cia402::DriveState;

  static constexpr std::int16_t kDefaultQuickStopOption = 6;

  void power_on() noexcept {
    state_ = DriveState::kSwitchOnDisabled;
    last_controlword_ = 0;
    cause_active_ = false;
    quick_stop_option_ = kDefaultQuickStopOption;
  }

  // 0x605A (any value is stored; only 0 is told apart, see the header comment).
  void set_quick_stop_option(std::int16_t code) noexcept { quick_stop_option_ = code; }
  std::int16_t quick_stop_option() const noexcept { return quick_stop_option_; }
  // Quick stop commands acted on in operation enabled (transition 11, or 11 + 12).
  std::uint32_t quick_stops() const noexcept { return quick_stops_; }

  // A new controlword value (from an RPDO or an SDO write). Returns true if the state changed.
  bool on_controlword(std::uint16_t cw) noexcept;

  // A fault occurs (cause_persists: fault reset is refused until clear_cause()).
  void raise_fault(bool cause_persists) noexcept;
  void clear_cause() noexcept { cause_active_ = false; }
  // The fault reaction (zero torque) completes at the next SYNC.
  void complete_fault_reaction() noexcept {
    if (state_ == DriveState::kFaultReactionActive) state_ = DriveState::kFault;
  }

  DriveState state() const noexcept { return state_; }
  bool torque_enabled() const noexcept { return state_ == DriveState::kOperationEnabled; }
  bool in_fault() const noexcept {
    return state_ == DriveState::kFault || state_ == DriveState::kFaultReactionActive;
  }
  bool cause_active() const noexcept { return cause_active_; }
  std::uint32_t faults() const noexcept { return faults_; }
  std::uint32_t fault_resets_refused() const noexcept { return fault_resets_refused_; }

  // The statusword: the state bits, voltage enabled (bit 4) while the power stage is on,
  // remote (bit 9: the drive obeys the bus), internal limit (bit 11) when asked.
  std::uint16_t statusword(bool internal_limit, bool warning) const noexcept;

 private:
  // Transition 11, or 11 + 12 with option code 0.
  DriveState quick_stop() noexcept {
    ++quick_stops_;
    return quick_stop_option_ == hal::can::cia402::kQuickStopDisableDrive ? DriveState::kSwitchOnDisabled
                                                                          : DriveState::kQuickStopActive;
  }

  DriveState state_ = DriveState::kNotReadyToSwitchOn;
  std::uint16_t last_controlword_ = 0;
  bool cause_active_ = false;
  std::int16_t quick_stop_option_ = kDefaultQuickStopOption;
  std::uint32_t quick_stops_ = 0;
  std::uint32_t faults_ = 0;
  std::uint32_t fault_resets_refused_ = 0;
};

}  // namespace nldo::sim::can
