// A beam sensor model's likelihood table, prepared once for the fused sensor model.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <vector>

namespace rangelib {

/// Throws std::invalid_argument unless the row-major t x t `table` is non-empty and every entry
/// is finite and non-negative. Counts with no early exit, so that the check vectorizes.
inline void check_sensor_table(const double* table, std::size_t t) {
  if (t == 0) throw std::invalid_argument("table must be a non-empty square (T, T) array");
  std::size_t good = 0;
  for (std::size_t i = 0; i < t * t; ++i)
    good += (table[i] >= 0.0) & (table[i] <= std::numeric_limits<double>::max());
  if (good != t * t) throw std::invalid_argument("table must hold finite non-negative values");
}

/// Likelihoods table[z, d] of a beam model (observed range z, cast range d, in table cells),
/// held as their logarithms. A filter weighs every scan with the same table, and the logs of a
/// scan's rows were most of a sensor-model call's fixed cost (70-140 us for a 100-beam scan
/// and a 201 x 201 table, by how many beams share a row).
class SensorTable {
 public:
  /// `table` is row-major t x t, finite and non-negative (std::invalid_argument otherwise).
  SensorTable(const double* table, std::size_t t) : t_(t) {
    check_sensor_table(table, t);
    logs_.resize(t * t);
    for (std::size_t i = 0; i < t * t; ++i) logs_[i] = std::log(table[i]);
  }

  /// T, the number of table cells along each axis.
  std::size_t size() const { return t_; }
  /// log table[z, d] for d = 0, ..., T - 1.
  const double* log_row(std::size_t z) const { return logs_.data() + z * t_; }

 private:
  std::size_t t_;
  std::vector<double> logs_;
};

}  // namespace rangelib
