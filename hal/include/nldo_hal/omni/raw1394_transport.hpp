// The real transport of the Omni backend: libraw1394 2.x (the juju firewire-core stack,
// /dev/fw*; it also runs on the old raw1394 stack). Host/Linux only; implemented in
// hal/src/omni/raw1394_transport.cpp, linked against -lraw1394.
//
// Two raw1394 handles on the same port: one for the asynchronous transactions and isochronous
// reception, one for isochronous transmission (libraw1394 allows one iso context per handle).
// Reception: the iso receive handler copies each packet into a preallocated ring that receive()
// pops; receive() waits with ppoll() on the handle's fd for at most the timeout and then runs
// ONE raw1394_loop_iterate(), so a call is bounded. Transmission: raw1394_iso_xmit_write()
// (no xmit handler, prebuffer 1), after processing the transmit handle's pending interrupt
// events without waiting, so that libraw1394's 64-packet queue never fills (a full queue makes
// xmit_write wait inside the library). Bus resets: the handle's bus reset handler counts them
// (and updates the generation); take_bus_reset() reports each once.
//
// UNVERIFIED without hardware: the iso start parameters (buffer sizes, irq interval, S100,
// prebuffering of xmit_write), the 125 us cycle vs 1 kHz packet rate interplay, and the exact
// errno values the juju stack gives after a bus reset.
#pragma once

#include <cstddef>
#include <cstdint>

#include "nldo_hal/omni/omni_transport.hpp"

struct raw1394_handle;  // libraw1394's opaque handle (raw1394handle_t)

namespace nldo::hal::omni {

class Raw1394Transport {
 public:
  static constexpr int kRingPackets = 16;
  static constexpr std::size_t kSlotBytes = 64;

  Raw1394Transport() = default;
  ~Raw1394Transport();
  Raw1394Transport(const Raw1394Transport&) = delete;
  Raw1394Transport& operator=(const Raw1394Transport&) = delete;

  OmniIo open(int port);  // idempotent while open
  void close() noexcept;
  int node_count() const;
  std::uint16_t local_node() const;
  OmniIo read_quadlet(std::uint16_t node, std::uint64_t addr, std::uint32_t& value);
  OmniIo write_bytes(std::uint16_t node, std::uint64_t addr, const std::uint8_t* data, std::size_t len);
  OmniIo allocate_channel(int& channel);
  void free_channel(int channel) noexcept;
  OmniIo start_iso(int rx_channel, int tx_channel);
  void stop_iso() noexcept;
  OmniIo receive(std::uint8_t* buffer, std::size_t capacity, std::size_t& len, std::uint32_t timeout_us) noexcept;
  OmniIo transmit(const std::uint8_t* data, std::size_t len) noexcept;
  bool take_bus_reset() noexcept;
  std::uint64_t now_us() const noexcept;

  bool is_open() const { return handle_ != nullptr; }
  int last_errno() const { return errno_; }  // errno of the last failed libraw1394 call
  int ports_found() const { return ports_; }  // from raw1394_get_port_info at the last open()
  std::uint32_t ring_overflows() const { return overflows_; }

  // Called from the C handlers (public so that the .cpp's free functions can reach them).
  void on_packet(const unsigned char* data, unsigned int len) noexcept;
  void on_bus_reset() noexcept { ++resets_seen_; }

 private:
  raw1394_handle* handle_ = nullptr;     // async + iso receive
  raw1394_handle* tx_handle_ = nullptr;  // iso transmit
  bool rx_running_ = false, tx_running_ = false;
  int errno_ = 0;
  int ports_ = 0;
  std::uint8_t ring_[kRingPackets][kSlotBytes] = {};
  std::size_t ring_len_[kRingPackets] = {};
  std::uint32_t head_ = 0, tail_ = 0, overflows_ = 0;
  std::uint32_t resets_seen_ = 0, resets_taken_ = 0;
};

static_assert(check_omni_transport<Raw1394Transport>());

}  // namespace nldo::hal::omni
