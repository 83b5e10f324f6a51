// Byte counts in messages (memory budgets), in the unit that reads best.
#pragma once

#include <cstddef>
#include <cstdio>
#include <string>

namespace rangelib {

/// "100 bytes", "1.9 KiB", "297 MiB": bytes below a KiB, else KiB below a MiB, else MiB (with
/// one decimal below ten of the unit).
inline std::string byte_size(std::size_t bytes) {
  if (bytes < 1024) return std::to_string(bytes) + (bytes == 1 ? " byte" : " bytes");
  const bool kib = bytes < (std::size_t(1) << 20);
  const double v = double(bytes) / (kib ? 1024.0 : 1048576.0);
  char buf[48];
  std::snprintf(buf, sizeof buf, v < 10 ? "%.1f %s" : "%.0f %s", v, kib ? "KiB" : "MiB");
  return buf;
}

}  // namespace rangelib
