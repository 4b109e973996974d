// Reads a machine's CAN description (CanMasterConfig) from JSON. Host, configure-time code
// (nlohmann-json3 in the .cpp, may allocate; the header stays freestanding for the lint). Every error names the field ("drives[2].gear_ratio: ...");
// unknown keys are errors too (a typo must not silently fall back to a default).
// Format: hal/src/can/configs/README.md; examples beside it.
#pragma once

#include <cstddef>

#include "nldo_hal/can/can_master_config.hpp"

namespace nldo::hal::can {

ConfigError parse_can_config(const char* json_text, CanMasterConfig& out);
ConfigError load_can_config(const char* path, CanMasterConfig& out);

// The bus-load report of a configuration as text (what nldo_can_busload prints), NUL-terminated
// and truncated to `size`. Returns true when every interface fits the period.
bool format_bus_load_report(const CanMasterConfig& config, char* buf, std::size_t size);

}  // namespace nldo::hal::can
