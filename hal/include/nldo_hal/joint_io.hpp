// The values that cross the hardware boundary, statically sized on N (joints) and Scalar (the
// controller's number type: double, float or fixed::Q). Nothing here allocates; every type is
// trivially copyable apart from the Eigen vectors (fixed size, no heap).
//
// Units: q in rad (revolute) or m (prismatic), qd in rad/s or m/s, torque in N.m or N,
// timestamps in microseconds of the backend's monotonic clock (Backend::now_us()).
#pragma once

#include <cstdint>

#include "nldo/core/error.hpp"
#include "nldo/core/event_count.hpp"
#include "nldo/core/types.hpp"

namespace nldo::hal {

// Per-joint status bits reported with every sample. A sample is usable only if kValid is set
// and kFault, kLimit and kStale are clear; kNotHomed means the position is relative to an
// unknown offset (the Omni homes in its inkwell, incremental encoders after an index pulse).
enum JointStatusBit : std::uint8_t {
  kJointValid = 1u << 0,     // the backend measured this joint in this sample
  kJointStale = 1u << 1,     // the backend knows this joint's value is not new (e.g. no TPDO)
  kJointFault = 1u << 2,     // the drive reports a fault (CiA 402 fault state, ODrive error)
  kJointLimit = 1u << 3,     // a hardware limit switch or the drive's position limit is hit
  kJointNotHomed = 1u << 4,  // position offset unknown
};

// One sample of all joints, as read() fills it.
template <class Scalar, int N>
struct JointState {
  Vec<Scalar, N> q = Vec<Scalar, N>::Zero();   // rad or m
  Vec<Scalar, N> qd = Vec<Scalar, N>::Zero();  // rad/s or m/s
  std::uint8_t status[N] = {};                 // JointStatusBit per joint
  std::uint64_t timestamp_us = 0;              // when it was measured (backend clock)
  // +1 per new measurement (wraps at 2^32; compared with !=, so wrapping is harmless). A
  // repeated counter means the data is not new (a stuck bus, a frozen FPGA, a lost packet
  // replaced by the previous one): the loop counts it as stale.
  std::uint32_t sample_counter = 0;
};

// What the loop commands each cycle. Joints outside enable_mask get zero torque from the
// backend whatever `torque` holds; a disabled backend outputs zero on every joint.
template <class Scalar, int N>
struct TorqueCommand {
  Vec<Scalar, N> torque = Vec<Scalar, N>::Zero();  // N.m or N
  std::uint32_t enable_mask = 0;                   // bit i = joint i may produce torque
};

template <int N>
constexpr std::uint32_t all_joints_mask() {
  static_assert(N >= 1 && N <= 32, "the enable mask is 32 bits");
  return N == 32 ? 0xFFFFFFFFu : ((1u << N) - 1u);
}

// Errors are values: every backend call returns one of these.
enum class HalStatus : std::uint8_t {
  kOk = 0,
  kTimeout,         // no new sample within the backend's deadline (missing sample)
  kStaleData,       // the backend knows the data it returned is old
  kMalformedInput,  // a frame/packet/command failed validation (length, range, non-finite)
  kDeviceFault,     // a drive or the device reports a fault (latched until reset_fault())
  kBusError,        // the bus itself failed (CAN bus-off, FireWire bus reset, socket error)
  kNotConfigured,   // call before configure() succeeded
  kNotEnabled,      // call that needs enable() first
  kInvalidConfig,   // configure() rejected the configuration
  kCount,           // sentinel: the number of codes (nldo::code_count<HalStatus>())
};

constexpr const char* to_string(HalStatus s) {
  switch (s) {
    case HalStatus::kOk: return "ok";
    case HalStatus::kTimeout: return "timeout (missing sample)";
    case HalStatus::kStaleData: return "stale data";
    case HalStatus::kMalformedInput: return "malformed input";
    case HalStatus::kDeviceFault: return "device fault";
    case HalStatus::kBusError: return "bus error";
    case HalStatus::kNotConfigured: return "not configured";
    case HalStatus::kNotEnabled: return "not enabled";
    case HalStatus::kInvalidConfig: return "invalid configuration";
    case HalStatus::kCount: break;
  }
  return "unknown";
}

// Per-backend counters, monotonically increasing (64-bit: they do not wrap), reset only by
// configure().
struct HalCounters {
  EventCount reads = 0;          // read() calls
  EventCount read_errors = 0;    // read() calls that returned != kOk
  EventCount writes = 0;         // write() calls
  EventCount write_errors = 0;   // write() calls that returned != kOk
  EventCount stale_samples = 0;  // samples delivered that the backend knows are old
  EventCount lost_samples = 0;   // samples that never arrived (timeouts, lost packets)
  EventCount malformed = 0;      // frames/commands rejected by validation
  EventCount faults = 0;         // device faults observed (rising edges)
  EventCount bus_errors = 0;     // bus-level failures
};

}  // namespace nldo::hal
