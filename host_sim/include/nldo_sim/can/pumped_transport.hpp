// A transport adapter for running a blocking CAN master and the drive emulator in ONE thread
// in simulated time (the in-process closed loop). The master's start-up (SDO exchanges, the
// enable handshake) waits with wait_readable(timeout); over a LoopbackBus nothing would ever
// arrive while it waits, because the emulator only runs when someone calls it. Here
// wait_readable() is where simulated time passes: it first lets the other side run
// (pump(0): the emulator answers what is queued), and if the master still has nothing to
// read, the whole timeout elapses (pump(timeout_us): the clock advances, the emulator runs
// again, e.g. for heartbeats). send() and receive() go straight to the endpoint.
//
// Pump: a callable `void(std::uint32_t elapsed_us) noexcept` that advances the simulated clock
// by elapsed_us and polls the emulator. SimClock is the master's clock reading that time.
#pragma once

#include <cstdint>

#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_transport.hpp"

namespace nldo::sim::can {

// Simulated time shared by the master (through SimClock) and the pump.
struct SimTime {
  std::uint64_t now_us = 0;
};

struct SimClock {
  const SimTime* time = nullptr;
  std::uint64_t now_us() const noexcept { return time->now_us; }
};

template <class Endpoint, class Pump>
class PumpedTransport {
 public:
  PumpedTransport(Endpoint& endpoint, Pump pump) : endpoint_(endpoint), pump_(pump) {}

  hal::can::CanIoResult send(const hal::can::CanFrame* frames, int count) noexcept { return endpoint_.send(frames, count); }
  hal::can::CanIoResult receive(hal::can::CanFrame* frames, int capacity) noexcept {
    return endpoint_.receive(frames, capacity);
  }
  bool wait_readable(std::uint32_t timeout_us) noexcept {
    ++waits_;
    pump_(0);
    if (endpoint_.pending() > 0) return true;
    pump_(timeout_us);
    return endpoint_.pending() > 0;
  }
  bool fd_enabled() const noexcept { return endpoint_.fd_enabled(); }
  std::uint32_t waits() const noexcept { return waits_; }

 private:
  Endpoint& endpoint_;
  Pump pump_;
  std::uint32_t waits_ = 0;
};

}  // namespace nldo::sim::can
