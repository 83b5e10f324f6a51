#include "rangelib/clusters.hpp"

#include "rangelib/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rangelib {
namespace {

constexpr double kPi = 3.141592653589793;
constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

/// floor(v / size) as an integer; the extremes for values past the int64 range and NaN, so that
/// the conversion stays defined. Selects, not branches: the loop over particles vectorizes.
inline std::int64_t bucket_index(double v, double size) {
  const double q = std::floor(v / size);
  const bool high = q >= 9.0e18, low = q < -9.0e18, nan = !(q == q);
  const std::int64_t i = std::int64_t(high || low || nan ? 0.0 : q);
  return high ? std::numeric_limits<std::int64_t>::max() - 1
              : low ? std::numeric_limits<std::int64_t>::min() + 1 : nan ? std::numeric_limits<std::int64_t>::max() : i;
}

template <class Key>
std::uint64_t hash(const Key& key) {  // odd multipliers, then one round of a 64-bit finaliser
  std::uint64_t h = std::uint64_t(key.i) * 0x9E3779B97F4A7C15ull ^
                    std::uint64_t(key.j) * 0xC2B2AE3D27D4EB4Full ^
                    std::uint64_t(key.k) * 0x165667B19E3779F9ull;
  h ^= h >> 29;
  h *= 0xBF58476D1CE4E5B9ull;
  return h ^ (h >> 32);
}

}  // namespace

void check_cells(const ClusterCells& cells) {
  if (!(std::isfinite(cells.xy) && cells.xy > 0 && std::isfinite(cells.theta) && cells.theta > 0))
    throw std::invalid_argument("cluster cells must be finite and > 0");
}

inline std::size_t Clusters::find(const Key& key) const {
  if (dense_) {
    if (key.i < i0_ || key.j < j0_ || key.k < 0 || key.k >= theta_bins_) return kNone;
    const std::uint64_t di = std::uint64_t(key.i) - std::uint64_t(i0_), dj = std::uint64_t(key.j) - std::uint64_t(j0_);
    if (di >= ni_ || dj >= nj_) return kNone;
    const std::uint32_t b = cells_[(di * nj_ + dj) * std::uint64_t(theta_bins_) + std::uint64_t(key.k)];
    return b ? b - 1 : kNone;
  }
  std::size_t slot = hash(key) & mask_;
  for (;; slot = (slot + 1) & mask_) {
    if (stamps_[slot] != stamp_) return kNone;
    if (keys_[slots_[slot]] == key) return slots_[slot];
  }
}

inline std::size_t Clusters::insert(const Key& key) {
  std::size_t slot = hash(key) & mask_;
  for (;; slot = (slot + 1) & mask_) {
    if (stamps_[slot] != stamp_) {
      stamps_[slot] = stamp_;
      slots_[slot] = std::uint32_t(keys_.size());
      keys_.push_back(key);
      return keys_.size() - 1;
    }
    if (keys_[slots_[slot]] == key) return slots_[slot];
  }
}

bool Clusters::fits_box(std::size_t n) {
  if (n == 0) return false;
  std::int64_t i0 = particle_keys_[0].i, i1 = i0, j0 = particle_keys_[0].j, j1 = j0;
  std::uint64_t off_bins = 0;  // a non-finite heading's bucket is past the bins
  // Selects and a bitwise or, not std::min and &&: this loop then vectorizes.
  const Key* keys = particle_keys_.data();
  for (std::size_t p = 0; p < n; ++p) {
    const std::int64_t i = keys[p].i, j = keys[p].j;
    i0 = i < i0 ? i : i0, i1 = i > i1 ? i : i1;
    j0 = j < j0 ? j : j0, j1 = j > j1 ? j : j1;
    off_bins |= std::uint64_t(keys[p].k) >= std::uint64_t(theta_bins_);
  }
  const bool headings = !off_bins;
  // At most about four cells a particle: clearing them costs less than hashing the particles.
  const std::uint64_t limit = 4 * std::uint64_t(n) + 4096;
  const std::uint64_t ni = std::uint64_t(i1) - std::uint64_t(i0) + 1, nj = std::uint64_t(j1) - std::uint64_t(j0) + 1;
  const std::uint64_t bins = std::uint64_t(theta_bins_);
  if (!headings || ni == 0 || nj == 0 || ni > limit || nj > limit / ni || bins > limit / (ni * nj)) return false;
  i0_ = i0, j0_ = j0, ni_ = ni, nj_ = nj;
  cells_.assign(ni * nj * bins, 0);
  return true;
}

std::size_t Clusters::bucket(const double* poses, std::size_t n, const ClusterCells& cells,
                             int threads) {
  check_cells(cells);
  if (n >= std::numeric_limits<std::uint32_t>::max())
    throw std::invalid_argument("too many particles to cluster");
  theta_bins_ = std::max<std::int64_t>(1, std::int64_t(std::floor(2.0 * kPi / cells.theta)));
  particle_keys_.resize(n);
  bucket_of_.resize(n);
  const double bin = 2.0 * kPi / double(theta_bins_);
  const std::int64_t bins = theta_bins_;
  parallel_for(n, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t p = begin; p < end; ++p) {
      const double* pose = poses + 3 * p;
      const double t = pose[2] - 2.0 * kPi * std::floor((pose[2] + kPi) / (2.0 * kPi));  // [-pi, pi)
      const std::int64_t k = bucket_index(t + kPi, bin);  // in [0, bins] for t in [-pi, pi): no division
      const std::int64_t wrapped = k >= bins ? k - bins : k < 0 ? k + bins : k;
      particle_keys_[p] = {bucket_index(pose[0], cells.xy), bucket_index(pose[1], cells.xy), t - t == 0.0 ? wrapped : k};
    }
  });
  keys_.clear();
  dense_ = fits_box(n);
  if (dense_) {
    const std::uint64_t bins = std::uint64_t(theta_bins_);
    for (std::size_t p = 0; p < n; ++p) {
      const Key& key = particle_keys_[p];
      const std::uint64_t di = std::uint64_t(key.i) - std::uint64_t(i0_), dj = std::uint64_t(key.j) - std::uint64_t(j0_);
      std::uint32_t& b = cells_[(di * nj_ + dj) * bins + std::uint64_t(key.k)];
      if (!b) {
        keys_.push_back(key);
        b = std::uint32_t(keys_.size());
      }
      bucket_of_[p] = b - 1;
    }
    return keys_.size();
  }
  std::size_t capacity = 16;
  while (capacity < 2 * n) capacity *= 2;
  if (slots_.size() < capacity) {
    slots_.assign(capacity, 0);
    stamps_.assign(capacity, 0);
    stamp_ = 0;
  }
  mask_ = slots_.size() - 1;
  if (++stamp_ == 0) {  // wrapped: forget every stamp
    std::fill(stamps_.begin(), stamps_.end(), 0);
    stamp_ = 1;
  }
  for (std::size_t p = 0; p < n; ++p)  // resampled copies sit together: often the last one's bucket
    bucket_of_[p] = p && particle_keys_[p] == particle_keys_[p - 1] ? bucket_of_[p - 1]
                                                                    : std::uint32_t(insert(particle_keys_[p]));
  return keys_.size();
}

inline std::uint32_t Clusters::root(std::uint32_t b) {
  while (parent_[b] != b) b = parent_[b] = parent_[parent_[b]];  // path halving
  return b;
}

std::size_t Clusters::label(const double* poses, std::size_t n, const ClusterCells& cells,
                            int threads) {
  const std::size_t m = bucket(poses, n, cells, threads);
  parent_.resize(m);
  for (std::size_t b = 0; b < m; ++b) parent_[b] = std::uint32_t(b);
  for (std::size_t b = 0; b < m; ++b) {
    const Key key = keys_[b];
    for (int di = 0; di <= 1; ++di)  // the 13 neighbours after it in (i, j, k) order
      for (int dj = -1; dj <= 1; ++dj)
        for (int dk = -1; dk <= 1; ++dk) {
          if (di == 0 && (dj < 0 || (dj == 0 && dk <= 0))) continue;
          const std::int64_t lim = std::numeric_limits<std::int64_t>::max() - 1;
          if (key.i >= lim || key.j >= lim || key.j <= -lim || key.k >= lim) continue;  // off the grid
          std::int64_t k = key.k + dk;
          k = k >= theta_bins_ ? k - theta_bins_ : k < 0 ? k + theta_bins_ : k;
          const Key other{key.i + di, key.j + dj, k};
          const std::size_t o = find(other);
          if (o == kNone) continue;
          const std::uint32_t a = root(std::uint32_t(b)), c = root(std::uint32_t(o));
          if (a != c) parent_[std::max(a, c)] = std::min(a, c);
        }
  }
  // Each root's cluster in order of first appearance, then parent_ holds each bucket's
  // cluster: one lookup a particle.
  cluster_of_root_.assign(m, std::numeric_limits<std::uint32_t>::max());
  std::uint32_t clusters = 0;
  for (std::size_t b = 0; b < m; ++b) {
    const std::uint32_t r = root(std::uint32_t(b));
    if (cluster_of_root_[r] == std::numeric_limits<std::uint32_t>::max()) cluster_of_root_[r] = clusters++;
    parent_[b] = r;
  }
  for (std::size_t b = 0; b < m; ++b) parent_[b] = cluster_of_root_[parent_[b]];
  labels_.resize(n);
  for (std::size_t p = 0; p < n; ++p) labels_[p] = parent_[bucket_of_[p]];
  return clusters;
}

std::size_t kld_particles(std::size_t bins, double epsilon, double z, std::size_t low,
                          std::size_t high) {
  if (!(epsilon > 0 && z > 0)) throw std::invalid_argument("kld epsilon and z must be > 0");
  if (low > high) throw std::invalid_argument("kld low must be <= high");
  if (bins <= 1) return low;
  const double k = double(bins - 1);
  const double a = 2.0 / (9.0 * k);
  const double wanted = std::ceil(k / (2.0 * epsilon) * std::pow(1.0 - a + std::sqrt(a) * z, 3));
  if (!(wanted < double(high))) return high;
  return std::max(low, std::size_t(wanted));
}

}  // namespace rangelib
