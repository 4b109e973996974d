// The CAN backend's clock on Linux: CLOCK_MONOTONIC in microseconds. A clock is any type with
// `std::uint64_t now_us() const noexcept`; tests use a manual one.
#pragma once

#include <cstdint>
#include <ctime>

namespace nldo::hal::can {

struct MonotonicClock {
  std::uint64_t now_us() const noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::uint64_t>(ts.tv_sec) * 1000000u + static_cast<std::uint64_t>(ts.tv_nsec) / 1000u;
  }
};

}  // namespace nldo::hal::can
