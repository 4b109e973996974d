// libraw1394 implementation of the Omni transport seam (see raw1394_transport.hpp).
#include "nldo_hal/omni/raw1394_transport.hpp"

#include <poll.h>
#include <libraw1394/raw1394.h>

#include <cerrno>
#include <cstring>
#include <ctime>

namespace nldo::hal::omni {
namespace {

Raw1394Transport* owner(raw1394handle_t h) { return static_cast<Raw1394Transport*>(raw1394_get_userdata(h)); }

extern "C" enum raw1394_iso_disposition recv_handler(raw1394handle_t h, unsigned char* data, unsigned int len,
                                                    unsigned char /*channel*/, unsigned char /*tag*/,
                                                    unsigned char /*sy*/, unsigned int /*cycle*/,
                                                    unsigned int /*dropped*/) {
  if (Raw1394Transport* t = owner(h)) t->on_packet(data, len);
  return RAW1394_ISO_OK;
}

extern "C" int bus_reset_handler(raw1394handle_t h, unsigned int generation) {
  raw1394_update_generation(h, generation);  // what the default handler does
  if (Raw1394Transport* t = owner(h)) t->on_bus_reset();
  return 0;
}

// Processes the events already pending on a handle (at most `limit`), never waiting.
void drain_pending(raw1394handle_t h, int limit) {
  for (int i = 0; i < limit; ++i) {
    pollfd p{raw1394_get_fd(h), POLLIN, 0};
    const timespec zero{0, 0};
    if (ppoll(&p, 1, &zero, nullptr) <= 0 || raw1394_loop_iterate(h) != 0) return;
  }
}

}  // namespace

Raw1394Transport::~Raw1394Transport() { close(); }

OmniIo Raw1394Transport::open(int port) {
  if (handle_ != nullptr) return OmniIo::kOk;
  if (port < 0) return OmniIo::kBadArgument;
  errno = 0;
  raw1394handle_t h = raw1394_new_handle();
  if (h == nullptr) {
    errno_ = errno;
    return OmniIo::kNoHandle;
  }
  raw1394_portinfo info[16];
  ports_ = raw1394_get_port_info(h, info, 16);
  if (ports_ < 0) {
    errno_ = errno;
    raw1394_destroy_handle(h);
    return OmniIo::kNoHandle;
  }
  if (port >= ports_) {  // no /dev/fw* host controller (or too few)
    errno_ = ENODEV;
    raw1394_destroy_handle(h);
    return OmniIo::kNoPort;
  }
  if (raw1394_set_port(h, port) != 0) {
    errno_ = errno;
    raw1394_destroy_handle(h);
    return OmniIo::kPortBusy;
  }
  raw1394handle_t tx = raw1394_new_handle_on_port(port);
  if (tx == nullptr) {
    errno_ = errno;
    raw1394_destroy_handle(h);
    return OmniIo::kPortBusy;
  }
  raw1394_set_userdata(h, this);
  raw1394_set_bus_reset_handler(h, bus_reset_handler);
  raw1394_busreset_notify(h, RAW1394_NOTIFY_ON);
  handle_ = h;
  tx_handle_ = tx;
  head_ = tail_ = 0;
  resets_taken_ = resets_seen_;
  return OmniIo::kOk;
}

void Raw1394Transport::close() noexcept {
  stop_iso();
  if (tx_handle_ != nullptr) raw1394_destroy_handle(tx_handle_);
  if (handle_ != nullptr) raw1394_destroy_handle(handle_);
  tx_handle_ = handle_ = nullptr;
}

int Raw1394Transport::node_count() const { return handle_ != nullptr ? raw1394_get_nodecount(handle_) : 0; }

std::uint16_t Raw1394Transport::local_node() const {
  return handle_ != nullptr ? raw1394_get_local_id(handle_) : std::uint16_t{0};
}

OmniIo Raw1394Transport::read_quadlet(std::uint16_t node, std::uint64_t addr, std::uint32_t& value) {
  if (handle_ == nullptr) return OmniIo::kNotOpen;
  quadlet_t q = 0;  // in bus (big-endian) byte order
  if (raw1394_read(handle_, node, addr, 4, &q) != 0) {
    errno_ = errno;
    return errno_ == EAGAIN ? OmniIo::kBusReset : OmniIo::kIoError;
  }
  unsigned char b[4];
  std::memcpy(b, &q, 4);
  value = (static_cast<std::uint32_t>(b[0]) << 24) | (static_cast<std::uint32_t>(b[1]) << 16) |
          (static_cast<std::uint32_t>(b[2]) << 8) | static_cast<std::uint32_t>(b[3]);
  return OmniIo::kOk;
}

OmniIo Raw1394Transport::write_bytes(std::uint16_t node, std::uint64_t addr, const std::uint8_t* data,
                                     std::size_t len) {
  if (handle_ == nullptr) return OmniIo::kNotOpen;
  if (data == nullptr || len == 0 || len > 4) return OmniIo::kBadArgument;  // juju: <= 4 bytes
  quadlet_t q = 0;
  std::memcpy(&q, data, len);  // bytes in wire order
  if (raw1394_write(handle_, node, addr, len, &q) != 0) {
    errno_ = errno;
    return errno_ == EAGAIN ? OmniIo::kBusReset : OmniIo::kIoError;
  }
  return OmniIo::kOk;
}

OmniIo Raw1394Transport::allocate_channel(int& channel) {
  if (handle_ == nullptr) return OmniIo::kNotOpen;
  for (int ch = 0; ch <= 62; ++ch)
    if (raw1394_channel_modify(handle_, static_cast<unsigned>(ch), RAW1394_MODIFY_ALLOC) == 0) {
      channel = ch;
      return OmniIo::kOk;
    }
  errno_ = errno;
  return OmniIo::kNoChannel;
}

void Raw1394Transport::free_channel(int channel) noexcept {
  if (handle_ != nullptr && channel >= 0 && channel <= 62)
    (void)raw1394_channel_modify(handle_, static_cast<unsigned>(channel), RAW1394_MODIFY_FREE);
}

OmniIo Raw1394Transport::start_iso(int rx_channel, int tx_channel) {
  if (handle_ == nullptr) return OmniIo::kNotOpen;
  if (rx_channel < 0 || rx_channel > 62 || tx_channel < 0 || tx_channel > 62) return OmniIo::kBadArgument;
  head_ = tail_ = 0;
  if (raw1394_iso_recv_init(handle_, recv_handler, 64, 64, static_cast<unsigned char>(rx_channel),
                            RAW1394_DMA_PACKET_PER_BUFFER, 1) != 0 ||
      raw1394_iso_recv_start(handle_, -1, -1, 0) != 0) {
    errno_ = errno;
    stop_iso();
    return OmniIo::kIsoError;
  }
  rx_running_ = true;
  // No xmit handler: packets are queued by raw1394_iso_xmit_write(); prebuffer 1 starts the
  // context with the first one (libraw1394's juju emulation starts it once prebuffer packets
  // are queued).
  if (raw1394_iso_xmit_init(tx_handle_, nullptr, 64, 16, static_cast<unsigned char>(tx_channel),
                            RAW1394_ISO_SPEED_100, 1) != 0 ||
      raw1394_iso_xmit_start(tx_handle_, -1, 1) != 0) {
    errno_ = errno;
    stop_iso();
    return OmniIo::kIsoError;
  }
  tx_running_ = true;
  return OmniIo::kOk;
}

void Raw1394Transport::stop_iso() noexcept {
  if (rx_running_ && handle_ != nullptr) raw1394_iso_shutdown(handle_);
  if (tx_running_ && tx_handle_ != nullptr) raw1394_iso_shutdown(tx_handle_);
  rx_running_ = tx_running_ = false;
}

void Raw1394Transport::on_packet(const unsigned char* data, unsigned int len) noexcept {
  if (head_ - tail_ >= static_cast<std::uint32_t>(kRingPackets)) {  // keep the newest: drop the oldest
    ++tail_;
    ++overflows_;
  }
  const std::uint32_t slot = head_ % kRingPackets;
  const std::size_t n = len < kSlotBytes ? len : kSlotBytes;
  std::memcpy(ring_[slot], data, n);
  ring_len_[slot] = len;  // the true length: > kSlotBytes is reported as kBufferTooSmall
  ++head_;
}

OmniIo Raw1394Transport::receive(std::uint8_t* buffer, std::size_t capacity, std::size_t& len,
                                 std::uint32_t timeout_us) noexcept {
  if (handle_ == nullptr || !rx_running_) return OmniIo::kNotOpen;
  if (head_ == tail_) {
    pollfd p{raw1394_get_fd(handle_), POLLIN, 0};
    const timespec ts{static_cast<time_t>(timeout_us / 1000000u), static_cast<long>(timeout_us % 1000000u) * 1000L};
    const int r = ppoll(&p, 1, &ts, nullptr);
    if (r < 0) {
      errno_ = errno;
      return errno_ == EINTR ? OmniIo::kTimeout : OmniIo::kIoError;
    }
    if (r > 0 && raw1394_loop_iterate(handle_) != 0) {
      errno_ = errno;
      return OmniIo::kIoError;
    }
    if (head_ == tail_) return OmniIo::kTimeout;
  }
  const std::uint32_t slot = tail_ % kRingPackets;
  ++tail_;
  len = ring_len_[slot];
  if (len > capacity || len > kSlotBytes) return OmniIo::kBufferTooSmall;
  std::memcpy(buffer, ring_[slot], len);
  return OmniIo::kOk;
}

OmniIo Raw1394Transport::transmit(const std::uint8_t* data, std::size_t len) noexcept {
  if (tx_handle_ == nullptr || !tx_running_) return OmniIo::kNotOpen;
  if (data == nullptr || len == 0 || len > 64) return OmniIo::kBadArgument;
  // xmit_write waits (inside libraw1394) while its 64-packet queue is full; the queue empties
  // only as the transmit interrupts are processed, so process the pending ones first: at one
  // packet per cycle the queue then never fills and the write does not wait.
  drain_pending(tx_handle_, 8);
  unsigned char copy[64];
  std::memcpy(copy, data, len);
  if (raw1394_iso_xmit_write(tx_handle_, copy, static_cast<unsigned>(len), 0, 0) != 0) {
    errno_ = errno;
    return OmniIo::kIsoError;
  }
  return OmniIo::kOk;
}

bool Raw1394Transport::take_bus_reset() noexcept {
  if (resets_taken_ == resets_seen_) return false;
  resets_taken_ = resets_seen_;
  return true;
}

std::uint64_t Raw1394Transport::now_us() const noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000u + static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
}

}  // namespace nldo::hal::omni
