// The transport seam of the Omni backend: the handful of libraw1394 operations the backend
// needs. Two implementations: Raw1394Transport (raw1394_transport.hpp, the real library) and
// host_sim's SimOmniTransport (a simulated Omni answering the same calls). The backend is a
// template over the transport (no virtual calls), checked by check_omni_transport<T>().
//
// Members (all return OmniIo unless stated):
//   open(int port)                         bind to FireWire port `port` (may allocate, block)
//   close() noexcept                       release everything (idempotent)
//   int node_count() const                 nodes on the bus (0 when not open)
//   std::uint16_t local_node() const       the host's own node id (0xFFC0 | n)
//   read_quadlet(node, addr, uint32& v)    4-byte async read; v in host byte order
//   write_bytes(node, addr, const uint8_t*, size_t len)   async write, len 1..4 (juju: <= 4)
//   allocate_channel(int& channel)         an isochronous channel in 0..62 from the IRM
//   free_channel(int channel) noexcept
//   start_iso(int rx_channel, int tx_channel)   host receive (64-byte max) + transmit (16 B, S100)
//   stop_iso() noexcept
//   --- cycle (noexcept, allocation-free, bounded) ---
//   receive(uint8_t* buf, size_t cap, size_t& len, uint32_t timeout_us) noexcept
//        the next received packet (oldest first), waiting at most timeout_us; kTimeout if none
//   transmit(const uint8_t* data, size_t len) noexcept   queue one packet on the tx channel
//   bool take_bus_reset() noexcept         true once per bus reset seen since the last call
//   uint64_t now_us() const noexcept       monotonic clock, microseconds
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>

namespace nldo::hal::omni {

enum class OmniIo : std::uint8_t {
  kOk = 0,
  kNoHandle,       // raw1394_new_handle failed: no FireWire stack / device node (errno kept)
  kNoPort,         // the requested port does not exist (no /dev/fw* host controller)
  kPortBusy,       // raw1394_set_port failed
  kNotOpen,        // call before open()
  kIoError,        // an async transaction failed (no ack, rcode error)
  kBadArgument,    // length or channel out of range
  kNoChannel,      // no free isochronous channel
  kIsoError,       // iso init/start failed
  kTimeout,        // no packet within the timeout
  kBufferTooSmall, // received packet longer than the caller's buffer (truncated: malformed)
  kBusReset,       // a bus reset invalidated the transaction (generation changed)
};

constexpr const char* to_string(OmniIo s) {
  switch (s) {
    case OmniIo::kOk: return "ok";
    case OmniIo::kNoHandle: return "no raw1394 handle (no FireWire stack or no permission on /dev/fw*)";
    case OmniIo::kNoPort: return "no such FireWire port";
    case OmniIo::kPortBusy: return "cannot bind the FireWire port";
    case OmniIo::kNotOpen: return "transport not open";
    case OmniIo::kIoError: return "asynchronous transaction failed";
    case OmniIo::kBadArgument: return "bad argument";
    case OmniIo::kNoChannel: return "no free isochronous channel";
    case OmniIo::kIsoError: return "isochronous start failed";
    case OmniIo::kTimeout: return "timeout";
    case OmniIo::kBufferTooSmall: return "packet larger than the buffer";
    case OmniIo::kBusReset: return "bus reset";
  }
  return "unknown";
}

namespace detail {
template <class T, class = void>
struct is_omni_transport : std::false_type {};
template <class T>
struct is_omni_transport<
    T, std::void_t<decltype(std::declval<T&>().open(0)), decltype(std::declval<T&>().close()),
                   decltype(std::declval<const T&>().node_count()), decltype(std::declval<const T&>().local_node()),
                   decltype(std::declval<T&>().read_quadlet(std::uint16_t{}, std::uint64_t{},
                                                            std::declval<std::uint32_t&>())),
                   decltype(std::declval<T&>().write_bytes(std::uint16_t{}, std::uint64_t{},
                                                           static_cast<const std::uint8_t*>(nullptr), std::size_t{})),
                   decltype(std::declval<T&>().allocate_channel(std::declval<int&>())),
                   decltype(std::declval<T&>().free_channel(0)), decltype(std::declval<T&>().start_iso(0, 0)),
                   decltype(std::declval<T&>().stop_iso()),
                   decltype(std::declval<T&>().receive(static_cast<std::uint8_t*>(nullptr), std::size_t{},
                                                       std::declval<std::size_t&>(), std::uint32_t{})),
                   decltype(std::declval<T&>().transmit(static_cast<const std::uint8_t*>(nullptr), std::size_t{})),
                   decltype(std::declval<T&>().take_bus_reset()), decltype(std::declval<const T&>().now_us())>>
    : std::bool_constant<
          noexcept(std::declval<T&>().receive(static_cast<std::uint8_t*>(nullptr), std::size_t{},
                                              std::declval<std::size_t&>(), std::uint32_t{})) &&
          noexcept(std::declval<T&>().transmit(static_cast<const std::uint8_t*>(nullptr), std::size_t{})) &&
          noexcept(std::declval<T&>().take_bus_reset()) && noexcept(std::declval<const T&>().now_us()) &&
          noexcept(std::declval<T&>().stop_iso()) && noexcept(std::declval<T&>().close()) &&
          std::is_same_v<decltype(std::declval<T&>().transmit(static_cast<const std::uint8_t*>(nullptr), std::size_t{})),
                         OmniIo>> {};
}  // namespace detail

template <class T>
constexpr bool check_omni_transport() {
  static_assert(detail::is_omni_transport<T>::value,
                "T does not implement the Omni transport seam (nldo_hal/omni/omni_transport.hpp); the "
                "cycle members receive, transmit, take_bus_reset, now_us, stop_iso, close must be noexcept");
  return true;
}

}  // namespace nldo::hal::omni
