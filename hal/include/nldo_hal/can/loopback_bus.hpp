// An in-memory CAN bus: the other side of the transport seam (can_transport.hpp) for unit
// tests and the in-process closed loop (master and drive emulator in one thread, stepped in
// turn). Every frame sent by one endpoint is delivered, in order, to every OTHER endpoint's
// receive queue (as on a bus; a sender does not see its own frames, like SocketCAN without
// CAN_RAW_RECV_OWN_MSGS). Fixed capacity, no allocation; NOT thread-safe (threads: use
// SocketCAN on vcan).
//
// Faults a test can inject, per endpoint: the next k sends fail with a chosen status (ENOBUFS
// and friends), an error frame appears in its receive queue, and receive-queue overflow (the
// queue is small on purpose when a test wants it) which is counted as on a real socket
// (SO_RXQ_OVFL) rather than silent.
#pragma once

#include <cstddef>
#include <cstdint>

#include "nldo_hal/can/can_frame.hpp"
#include "nldo_hal/can/can_transport.hpp"

namespace nldo::hal::can {

template <int QueueCapacity = 256, int MaxEndpoints = 4>
class LoopbackBus {
  static_assert(QueueCapacity >= 1 && MaxEndpoints >= 2, "a bus needs room and two ends");

 public:
  class Endpoint {
   public:
    Endpoint() = default;

    CanIoResult send(const CanFrame* frames, int count) noexcept {
      CanIoResult r;
      if (bus_ == nullptr) return {0, CanIoStatus::kDown, 0};
      for (int i = 0; i < count; ++i) {
        if (fail_sends_ > 0) {
          --fail_sends_;
          r.status = fail_status_;
          return r;
        }
        if ((frames[i].flags & kFrameFd) && !fd_enabled_) {
          r.status = CanIoStatus::kError;
          r.os_errno = 22;  // EINVAL, as SocketCAN answers an FD frame on a classic socket
          return r;
        }
        bus_->deliver(index_, frames[i]);
        ++sent_;
        ++r.frames;
      }
      return r;
    }

    CanIoResult receive(CanFrame* frames, int capacity) noexcept {
      CanIoResult r;
      while (r.frames < capacity && count_ > 0) {
        frames[r.frames++] = queue_[head_];
        head_ = (head_ + 1) % QueueCapacity;
        --count_;
      }
      if (r.frames == 0) r.status = CanIoStatus::kWouldBlock;
      return r;
    }

    // In-memory: readable now or never (single-threaded), so the timeout is not waited.
    bool wait_readable(std::uint32_t /*timeout_us*/) noexcept { return count_ > 0; }
    bool fd_enabled() const noexcept { return fd_enabled_; }
    void set_fd_enabled(bool on) noexcept { fd_enabled_ = on; }

    // Fault injection.
    void fail_next_sends(int count, CanIoStatus status) noexcept {
      fail_sends_ = count;
      fail_status_ = status;
    }
    // Puts a frame (e.g. an error frame with kFrameError) into this endpoint's queue only.
    bool inject_received(const CanFrame& f) noexcept { return push(f); }

    int pending() const noexcept { return count_; }
    std::uint32_t frames_sent() const noexcept { return sent_; }
    std::uint32_t rx_overflows() const noexcept { return overflows_; }  // frames dropped: queue full

   private:
    friend class LoopbackBus;
    bool push(const CanFrame& f) noexcept {
      if (count_ == QueueCapacity) {
        ++overflows_;
        return false;
      }
      queue_[(head_ + count_) % QueueCapacity] = f;
      ++count_;
      return true;
    }

    LoopbackBus* bus_ = nullptr;
    int index_ = -1;
    CanFrame queue_[QueueCapacity];
    int head_ = 0, count_ = 0;
    int fail_sends_ = 0;
    CanIoStatus fail_status_ = CanIoStatus::kOk;
    bool fd_enabled_ = true;
    std::uint32_t sent_ = 0, overflows_ = 0;
  };

  LoopbackBus() = default;
  LoopbackBus(const LoopbackBus&) = delete;
  LoopbackBus& operator=(const LoopbackBus&) = delete;

  // Attaches an endpoint (it must outlive the bus's use). False when the bus is full.
  bool attach(Endpoint& e) noexcept {
    if (endpoints_ == MaxEndpoints || e.bus_ != nullptr) return false;
    e.bus_ = this;
    e.index_ = endpoints_;
    ep_[endpoints_++] = &e;
    return true;
  }

  std::uint32_t frames_on_bus() const noexcept { return frames_; }

 private:
  void deliver(int from, const CanFrame& f) noexcept {
    ++frames_;
    for (int i = 0; i < endpoints_; ++i)
      if (i != from) ep_[i]->push(f);
  }

  Endpoint* ep_[MaxEndpoints] = {};
  int endpoints_ = 0;
  std::uint32_t frames_ = 0;
};

static_assert(is_can_transport_v<LoopbackBus<>::Endpoint>, "the loopback endpoint is a transport");

}  // namespace nldo::hal::can
