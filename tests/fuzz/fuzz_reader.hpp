// The byte reader every fuzz target decodes its input with: little-endian integers, and zeros
// past the end of the input (a short input is a valid one that reads as zeros from there on).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace nldo::fuzz {

struct Reader {
  const std::uint8_t* p;
  std::size_t n;
  bool empty() const { return n == 0; }
  std::uint8_t u8() {
    if (n == 0) return 0;
    --n;
    return *p++;
  }
  std::uint16_t u16() { return static_cast<std::uint16_t>(u8() | (u8() << 8)); }
  std::uint32_t u32() {
    return static_cast<std::uint32_t>(u16()) | (static_cast<std::uint32_t>(u16()) << 16);
  }
  // One input value: mostly a moderate number (int16 / 512), sometimes raw double bits or a
  // non-finite one.
  double value() {
    const std::uint8_t k = u8();
    if (k == 0xFE) return std::nan("");
    if (k == 0xFD) return HUGE_VAL;
    if (k == 0xFC) return -HUGE_VAL;
    if (k == 0xFF) {
      std::uint64_t bits = 0;
      for (int i = 0; i < 8; ++i) bits |= static_cast<std::uint64_t>(u8()) << (8 * i);
      double d;
      std::memcpy(&d, &bits, sizeof d);
      return d;
    }
    const std::int16_t s = static_cast<std::int16_t>(k | (u8() << 8));
    return s / 512.0;
  }
};

}  // namespace nldo::fuzz
