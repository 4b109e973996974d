// The CiA 402 master's diagnostics counters (CanBackend::can_counters()): what crossed the bus,
// what was ignored and why, and how often each fault code was detected. Plain data, updated in
// the cycle without allocation.
#pragma once

#include <cstdint>

#include "nldo/core/error.hpp"
#include "nldo/core/event_count.hpp"
#include "nldo_hal/can/can_fault.hpp"

namespace nldo::hal::can {

struct CanCounters {
  EventCount rx_frames = 0, tx_frames = 0;
  EventCount tpdos = 0;                // well-formed TPDOs decoded
  EventCount complete_samples = 0;     // drive-cycles with a complete TPDO set
  EventCount missed_tpdo_cycles = 0;   // drive-cycles without one
  EventCount emcy = 0, emcy_resets = 0;
  EventCount heartbeats = 0;
  EventCount stale_heartbeats = 0;     // pre-operational, after NMT start, before the drive's first
                                          // operational one: sent before it acted on the start (not judged)
  EventCount unknown_ids = 0;          // ids routed to nothing: ignored
  EventCount wrong_length = 0;         // known id, wrong DLC / malformed payload: ignored
  EventCount unexpected_frames = 0;    // e.g. an SDO reply or RTR in the cycle: ignored
  EventCount error_frames = 0, error_passive = 0, bus_off = 0, controller_rx_overflow = 0;
  EventCount error_active_recoveries = 0;  // error-passive -> error-active again (kCtrlActive)
  EventCount rx_backlog = 0;           // read() hit its batch bound; the rest waits a cycle
  EventCount kernel_rx_dropped = 0;    // transports with rx_dropped() (SocketCAN SO_RXQ_OVFL): sum
  EventCount tx_failures = 0;          // cycles whose frames did not all go out
  EventCount tx_no_buffers = 0;        // of which ENOBUFS / EAGAIN
  EventCount torque_saturations = 0;   // i16 target torque clamped
  EventCount torque_limited = 0;       // joint torque limit clamped
  EventCount sdo_requests = 0, sdo_aborts = 0, sdo_timeouts = 0;
  EventCount faults_by_code[code_count<CanFault>()] = {};

  EventCount fault_count(CanFault f) const { return code_in_range(f) ? faults_by_code[static_cast<int>(f)] : 0u; }
  void count_fault(CanFault f) {
    if (code_in_range(f)) ++faults_by_code[static_cast<int>(f)];
  }
};

}  // namespace nldo::hal::can
