// The hardware abstraction: what every backend (simulation, CAN/CiA 402, ODrive, MIT, the
// FireWire PHANToM Omni) implements, and a compile-time check of it.
//
// Selection is at compile time: the control loop (nldo_fw/control_loop.hpp) is a template over
// the backend type, so the 1 kHz path has no virtual calls and every backend call can inline.
// There is no base class; a backend is any type that passes check_backend<B>().
//
// ---------------------------------------------------------------------------------------------
// Lifecycle (ros2_control SystemInterface style). State of the backend in brackets.
//
//   construction / init     [unconfigured]  backend-specific (a constructor or an init(Config)
//        |                                  the application calls; not part of the concept).
//        |                                  Takes the description (node ids, channels, signs,
//        |                                  encoder scales). MAY allocate (host), open devices.
//   configure()             [configured]    Binds and checks the device: CiA 402 PDO mapping by
//        |                                  SDO while pre-operational, Omni channel allocation
//        |                                  and start of isochronous streaming, sim: period.
//        |                                  LAST call that may allocate or block for long.
//        |                                  Resets the counters. Returns kInvalidConfig,
//        |                                  kBusError, kDeviceFault, kTimeout or kOk.
//   read() / write()        [configured]    Allowed before enable: the loop validates sensors
//        |                                  with the drives off. write() outputs ZERO torque on
//        |                                  every joint while not enabled, whatever it is given,
//        |                                  and returns kOk.
//   enable()                [enabled]       Arms the drives (CiA 402 shutdown -> switch on ->
//        |                                  enable operation; Omni control bit 3). Output torque
//        |                                  stays zero until the next write(). Returns
//        |                                  kNotConfigured, kDeviceFault (a latched fault
//        |                                  refuses to enable), kTimeout or kOk.
//   cycle: read(state)      once per period. Fills `state` with the newest sample and returns
//          write(command)   kOk, or returns the error and leaves `state` unchanged (kTimeout:
//        |                  nothing new arrived within the deadline; kBusError; kDeviceFault:
//        |                  a drive is in fault, and here `state` MAY be filled with the
//        |                  kJointFault bit on the faulted joints, for telemetry). A backend that can tell its data is old sets
//        |                  kJointStale or repeats the sample counter. write() sends the
//        |                  torque of the joints in enable_mask (others zero); a non-finite
//        |                  value is rejected (kMalformedInput) and zero is sent instead.
//        |                  Both touch only preallocated state: no allocation, no locks that a
//        |                  lower-priority thread holds, bounded time. Both are noexcept.
//   disable()               [configured]    Zero torque and disarm (CiA 402 disable voltage or
//                                           quick stop; Omni motors-off). Must be callable in
//                                           ANY state (also unconfigured and faulted), must be
//                                           idempotent, noexcept, and must not allocate: it is
//                                           the fault path.
//   reset_fault()           [configured]    Clears a latched device fault (CiA 402 fault reset:
//                                           rising edge of controlword bit 7). Returns
//                                           kDeviceFault if the cause persists, kOk otherwise.
//                                           Never re-enables.
//   now_us()                                The backend's monotonic clock in microseconds (the
//                                           same clock as JointState::timestamp_us), used by
//                                           the loop's sample-age (timeout) check. noexcept.
//   counters()                              HalCounters, read-only.
//
// On a fault the CALLER (the loop) commands zero torque and calls disable() before anything
// else (bookkeeping, telemetry, logging). A backend that detects a device fault by itself in
// read() reports kDeviceFault; it does not need to disable on its own, but it may (drives do).
// ---------------------------------------------------------------------------------------------
#pragma once

#include <cstdint>
#include <type_traits>
#include <utility>

#include "nldo_hal/joint_io.hpp"

namespace nldo::hal {

namespace detail {

template <class B, class = void>
struct has_types : std::false_type {};
template <class B>
struct has_types<B, std::void_t<typename B::Scalar, decltype(B::kDof)>> : std::true_type {};

template <class B>
using State = JointState<typename B::Scalar, B::kDof>;
template <class B>
using Command = TorqueCommand<typename B::Scalar, B::kDof>;

#define NLDO_HAL_DETECT(name, expr)                                                       \
  template <class B, class = void>                                                        \
  struct name : std::false_type {};                                                       \
  template <class B>                                                                      \
  struct name<B, std::void_t<decltype(expr)>>                                             \
      : std::bool_constant<std::is_same_v<decltype(expr), HalStatus>> {};

NLDO_HAL_DETECT(has_configure, std::declval<B&>().configure())
NLDO_HAL_DETECT(has_enable, std::declval<B&>().enable())
NLDO_HAL_DETECT(has_disable, std::declval<B&>().disable())
NLDO_HAL_DETECT(has_reset_fault, std::declval<B&>().reset_fault())
NLDO_HAL_DETECT(has_read, std::declval<B&>().read(std::declval<State<B>&>()))
NLDO_HAL_DETECT(has_write, std::declval<B&>().write(std::declval<const Command<B>&>()))
#undef NLDO_HAL_DETECT

template <class B, class = void>
struct has_now_us : std::false_type {};
template <class B>
struct has_now_us<B, std::void_t<decltype(std::declval<const B&>().now_us())>>
    : std::bool_constant<std::is_same_v<decltype(std::declval<const B&>().now_us()), std::uint64_t>> {};

template <class B, class = void>
struct has_counters : std::false_type {};
template <class B>
struct has_counters<B, std::void_t<decltype(std::declval<const B&>().counters())>>
    : std::is_convertible<decltype(std::declval<const B&>().counters()), const HalCounters&> {};

template <class B>
constexpr bool hot_path_noexcept() {
  return noexcept(std::declval<B&>().read(std::declval<State<B>&>())) &&
         noexcept(std::declval<B&>().write(std::declval<const Command<B>&>())) &&
         noexcept(std::declval<B&>().disable()) && noexcept(std::declval<const B&>().now_us());
}

template <class B, bool = has_types<B>::value>
struct is_backend : std::false_type {};
template <class B>
struct is_backend<B, true>
    : std::bool_constant<has_configure<B>::value && has_enable<B>::value && has_disable<B>::value &&
                         has_reset_fault<B>::value && has_read<B>::value && has_write<B>::value &&
                         has_now_us<B>::value && has_counters<B>::value> {};

}  // namespace detail

// True iff B provides every member of the lifecycle above with the right signature.
template <class B>
inline constexpr bool is_backend_v = detail::is_backend<B>::value;

// The concept check: static_assert(hal::check_backend<B>()) names the first missing piece.
template <class B>
constexpr bool check_backend() {
  static_assert(detail::has_types<B>::value, "a backend defines `using Scalar` and `static constexpr int kDof`");
  if constexpr (detail::has_types<B>::value) {
    static_assert(B::kDof >= 1 && B::kDof <= 32, "kDof must be in [1, 32] (32-bit enable mask)");
    static_assert(detail::has_configure<B>::value, "missing HalStatus configure()");
    static_assert(detail::has_enable<B>::value, "missing HalStatus enable()");
    static_assert(detail::has_disable<B>::value, "missing HalStatus disable() noexcept");
    static_assert(detail::has_reset_fault<B>::value, "missing HalStatus reset_fault()");
    static_assert(detail::has_read<B>::value, "missing HalStatus read(JointState<Scalar, kDof>&) noexcept");
    static_assert(detail::has_write<B>::value, "missing HalStatus write(const TorqueCommand<Scalar, kDof>&) noexcept");
    static_assert(detail::has_now_us<B>::value, "missing std::uint64_t now_us() const noexcept");
    static_assert(detail::has_counters<B>::value, "missing const HalCounters& counters() const");
    if constexpr (detail::is_backend<B>::value)
      static_assert(detail::hot_path_noexcept<B>(), "read, write, disable and now_us must be noexcept");
  }
  return true;
}

}  // namespace nldo::hal
