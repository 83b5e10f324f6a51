// Clusters of a particle set: buckets of an (x, y, heading) grid, joined when they are
// neighbours, as ROS AMCL clusters the leaves of its kd-tree.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rangelib {

/// The bucket size of a clustering: metres in x and y, radians in heading.
struct ClusterCells {
  double xy = 0.5;
  double theta = 0.17453292519943295;
};

/// Throws std::invalid_argument unless both sizes are finite and > 0.
void check_cells(const ClusterCells& cells);

/// Buckets and clusters of one particle set, its scratch kept between calls (no allocation once
/// the set stops growing). A bucket is (floor(x / xy), floor(y / xy), heading bin), the heading
/// in floor(2 pi / theta) bins over [-pi, pi); two buckets are neighbours when each index
/// differs by at most 1, heading bins wrapping around (26-connectivity). A non-finite
/// coordinate falls in a bucket of its own kind.
class Clusters {
 public:
  /// Buckets of poses (n x 3); returns how many. bucket_of() then holds each pose's bucket.
  std::size_t bucket(const double* poses, std::size_t n, const ClusterCells& cells, int threads);
  /// bucket(), then the connected buckets as clusters; returns how many. labels() then holds
  /// each pose's cluster, numbered from 0.
  std::size_t label(const double* poses, std::size_t n, const ClusterCells& cells, int threads);

  const std::vector<std::uint32_t>& bucket_of() const { return bucket_of_; }
  const std::vector<std::uint32_t>& labels() const { return labels_; }
  std::size_t buckets() const { return keys_.size(); }

 private:
  struct Key {
    std::int64_t i, j, k;
    bool operator==(const Key& o) const { return i == o.i && j == o.j && k == o.k; }
  };
  std::size_t find(const Key& key) const;  // bucket index, or SIZE_MAX
  std::size_t insert(const Key& key);      // bucket index (new or found)
  std::uint32_t root(std::uint32_t b);
  /// Whether the keys' box is small enough to index directly (then sets it up).
  bool fits_box(std::size_t n);

  // A cloud whose buckets span a small box (a tracking cloud: a few metres) indexes a dense
  // array of the box's cells; a spread one (a global start) the hash table. Buckets are
  // numbered in the order their first particle comes, either way.
  bool dense_ = false;
  std::int64_t i0_ = 0, j0_ = 0;
  std::size_t ni_ = 0, nj_ = 0;
  std::vector<std::uint32_t> cells_;  // bucket + 1, 0 empty

  std::int64_t theta_bins_ = 1;
  std::vector<Key> particle_keys_, keys_;
  std::vector<std::uint32_t> bucket_of_, labels_, parent_, cluster_of_root_;
  std::vector<std::uint32_t> slots_;       // open addressing: bucket + 1, 0 empty
  std::vector<std::uint32_t> stamps_;      // slot valid when its stamp is the current one
  std::uint32_t stamp_ = 0;
  std::size_t mask_ = 0;
};

/// Particles KLD-sampling wants for `bins` occupied bins (Fox 2003): the count that bounds the
/// K-L distance by `epsilon` with the probability whose upper standard normal quantile is `z`,
/// clipped to [low, high]; `low` for one bin or none.
std::size_t kld_particles(std::size_t bins, double epsilon, double z, std::size_t low,
                          std::size_t high);

}  // namespace rangelib
