// A transport decorator for single-threaded, in-process runs: the CiA 402 master and a drive
// emulator (or a test's scripted drives) in ONE thread over a LoopbackBus. The master's
// start-up and enable exchanges block until the drives answer; here the drives answer because
// every send() and every wait of the master lets the other side run:
//   send()           inner.send(), then peer.pump()
//   wait_readable(t) if nothing is pending: peer.advance_us(t) (a manual clock: simulated time
//                    passes while the master waits), peer.pump(); then whether a frame is pending
// Peer: `void pump() noexcept` (the drives read their endpoints and answer) and
// `void advance_us(std::uint32_t) noexcept`. Use the same manual clock as the master's Clock.
#pragma once

#include <cstdint>

#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_transport.hpp"

namespace nldo::hal::can {

template <class Inner, class Peer>
class PumpedTransport {
 public:
  PumpedTransport(Inner& inner, Peer& peer) : inner_(&inner), peer_(&peer) {}

  CanIoResult send(const CanFrame* frames, int count) noexcept {
    const CanIoResult r = inner_->send(frames, count);
    peer_->pump();
    return r;
  }
  CanIoResult receive(CanFrame* frames, int capacity) noexcept { return inner_->receive(frames, capacity); }
  bool wait_readable(std::uint32_t timeout_us) noexcept {
    if (inner_->wait_readable(0)) return true;
    peer_->advance_us(timeout_us == 0 ? 1u : timeout_us);
    peer_->pump();
    return inner_->wait_readable(0);
  }
  bool fd_enabled() const noexcept { return inner_->fd_enabled(); }
  Inner& inner() noexcept { return *inner_; }

 private:
  Inner* inner_;
  Peer* peer_;
};

}  // namespace nldo::hal::can
