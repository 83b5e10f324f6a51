// Compiled with -fno-trapping-math (CMakeLists.txt): under GCC's default -ftrapping-math
// std::floor does not vectorize, and no code here reads floating-point exception flags.
#include "rangelib/angle_bins.hpp"

namespace rangelib {

void AngleBins::nearest_many(double a, const double* angle, std::size_t k, int* bin) const {
  // nearest()'s arithmetic, with the rare far turns (and non-finite headings) left to it.
  int far = 0;
  for (std::size_t j = 0; j < k; ++j) {
    const double q = std::floor((a + angle[j]) * per_radian_ + 0.5);
    const bool near = std::abs(q) < 1e15;
    far += !near;
    const int i = int(near ? q - turn_ * std::floor(q * inv_count_) : 0.0);
    bin[j] = i + count_ * (i < 0) - count_ * (i >= count_);  // wrap(i), without branches
  }
  if (far)
    for (std::size_t j = 0; j < k; ++j) bin[j] = nearest(a + angle[j]);
}

}  // namespace rangelib
