// Discretization of headings into equal angle bins, shared by the precomputed methods.
#pragma once

#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace rangelib {

/// `count` bins over the full turn; bin k is centred on heading 2 pi k / count, so a heading
/// goes to the nearest bin centre.
class AngleBins {
 public:
  explicit AngleBins(int count) : count_(count) {
    if (count < 1)
      throw std::invalid_argument("theta_bins must be >= 1, got " + std::to_string(count));
    per_radian_ = count / (2.0 * M_PI);
    turn_ = count;
    inv_count_ = 1.0 / count;
  }

  int count() const { return count_; }
  /// Centre heading of bin k, radians in [0, 2 pi).
  double angle(int k) const { return k / per_radian_; }
  /// The bin whose centre is nearest to heading `theta` (radians, any finite value; 0 for others).
  int nearest(double theta) const {
    const double q = std::floor(theta * per_radian_ + 0.5);
    if (!(std::abs(q) < 1e15))  // far turns; a non-finite heading still gets a bin
      return std::isfinite(q) ? wrap(std::fmod(q, double(count_))) : 0;
    return wrap(q - turn_ * std::floor(q * inv_count_));  // within a turn of [0, count)
  }

  /// bin[j] = nearest(a + angle[j]) for j < k, several headings per instruction where the
  /// compiler can (angle_bins.cpp).
  void nearest_many(double a, const double* angle, std::size_t k, int* bin) const;

 private:
  /// k, within one turn of [0, count), as a bin index.
  int wrap(double k) const {
    const int i = int(k);
    return i < 0 ? i + count_ : i >= count_ ? i - count_ : i;
  }

  int count_;
  double per_radian_, turn_, inv_count_;  // turn_: count as a double
};

}  // namespace rangelib
