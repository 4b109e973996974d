// A transport adapter for running a blocking CAN master and its drives (the drive emulator, or
// the scripted drives of the master's unit tests) in ONE thread in simulated time. The
// master's start-up (SDO exchanges, the enable handshake) waits with wait_readable(timeout);
// over a LoopbackBus nothing would ever arrive while it waits, because the drives only run
// when someone calls them. Here wait_readable() is where simulated time passes: it first lets
// the other side run (pump(0): the drives answer what is queued), and if the master still has
// nothing to read, the whole timeout elapses (pump(timeout_us): the clock advances, the drives
// run again, e.g. for heartbeats). A wait of 0 us still advances 1 us, so a poll loop always
// makes progress. With PumpOnSend::kYes the drives also run right after every send() (the
// unit tests' rig: every request is answered before the master's next step); else send() and
// receive() go straight to the endpoint.
//
// Pump: a callable `void(std::uint32_t elapsed_us) noexcept` that advances the simulated clock
// by elapsed_us and polls the drives. SimClock is the master's clock reading that time.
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

// The pump of an in-process rig: simulated time advances by what the master waits, and the
// emulated drives (DriveEmulator) answer at the new time through the plant coupling.
template <class Emulator, class Coupling>
struct EmulatorPump {
  SimTime* time;
  Emulator* emu;
  Coupling* coupling;
  void operator()(std::uint32_t elapsed_us) noexcept {
    time->now_us += elapsed_us;
    emu->poll(time->now_us, *coupling);
  }
};

enum class PumpOnSend : bool { kNo = false, kYes = true };

template <class Endpoint, class Pump>
class PumpedTransport {
 public:
  PumpedTransport(Endpoint& endpoint, Pump pump, PumpOnSend on_send = PumpOnSend::kNo)
      : endpoint_(&endpoint), pump_(pump), pump_on_send_(on_send == PumpOnSend::kYes) {}

  hal::can::CanIoResult send(const hal::can::CanFrame* frames, int count) noexcept {
    const hal::can::CanIoResult r = endpoint_->send(frames, count);
    if (pump_on_send_) pump_(0);
    return r;
  }
  hal::can::CanIoResult receive(hal::can::CanFrame* frames, int capacity) noexcept {
    return endpoint_->receive(frames, capacity);
  }
  bool wait_readable(std::uint32_t timeout_us) noexcept {
    ++waits_;
    pump_(0);
    if (endpoint_->pending() > 0) return true;
    pump_(timeout_us == 0 ? 1u : timeout_us);
    return endpoint_->pending() > 0;
  }
  bool fd_enabled() const noexcept { return endpoint_->fd_enabled(); }
  std::uint32_t waits() const noexcept { return waits_; }
  Endpoint& endpoint() noexcept { return *endpoint_; }

 private:
  Endpoint* endpoint_;
  Pump pump_;
  bool pump_on_send_;
  std::uint32_t waits_ = 0;
};

}  // namespace nldo::sim::can
