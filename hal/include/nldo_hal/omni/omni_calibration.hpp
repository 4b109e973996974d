// Per-device calibration of the Omni: the DAC -> torque scale and sign of each motor (not
// public in any source: measured, see the procedure in omni_calibration_file.hpp) and the
// joint angles of the inkwell (home) pose. Plain data; loaded on the host from a JSON file at
// init, never in the cycle.
#pragma once

#include <cmath>

namespace nldo::hal::omni {

struct MotorCalibration {
  double nm_per_count = 0.0;  // motor torque per DAC count about 0x7FF, N.m/count (> 0)
  int sign = 1;               // +1 or -1: a positive DAC offset drives the motor angle positive (+1)
};

struct OmniCalibration {
  // false: the backend streams and reports positions but refuses enable() (no torque output).
  bool torque_calibrated = false;
  MotorCalibration motor[3] = {};
  // Joint angles (theta1, theta2, theta3, rad) in the inkwell. One driver uses (0, +0.23, -0.37)
  // relative to its zero; the study's simulated arm docks at (0, 0, 0).
  double home_angle_rad[3] = {0.0, 0.0, 0.0};
  // The 11-digit serial of the device this file belongs to; empty = accept any Omni.
  char serial[12] = {};
};

// Empty string if usable; otherwise what is wrong (static text, no allocation).
inline const char* validate(const OmniCalibration& c) {
  for (double h : c.home_angle_rad)
    if (!std::isfinite(h) || std::fabs(h) > 7.0) return "home_angle_rad must be finite and within +-7 rad";
  if (!c.torque_calibrated) return "";
  for (const MotorCalibration& m : c.motor) {
    if (!std::isfinite(m.nm_per_count) || !(m.nm_per_count > 0.0) || m.nm_per_count > 1.0)
      return "motor nm_per_count must be finite and in (0, 1] N.m/count";
    if (m.sign != 1 && m.sign != -1) return "motor sign must be +1 or -1";
  }
  return "";
}

}  // namespace nldo::hal::omni
