// The particle filter's state and its step in C++: particles and weights kept between steps,
// the odometry motion models, the weighing of a sensor kernel's log-likelihoods, resampling with
// KLD-sampling's count and the kept modes, and the pose estimate. Random numbers are the
// counter-based generator's, keyed by (seed, stream, particle): each call that draws takes the
// next stream, so a run repeats exactly and never depends on the thread count.
#pragma once

#include "rangelib/clusters.hpp"
#include "rangelib/grid.hpp"
#include "rangelib/resampling.hpp"

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace rangelib {

/// Gaussian noise on the increment in the robot frame: standard deviations sigma_x + k_trans |t|,
/// sigma_y + k_trans |t|, sigma_theta + k_rot |dtheta| (t: the translation, metres).
struct GaussianNoise {
  double sigma_x, sigma_y, sigma_theta, k_trans, k_rot;
};

/// sample_motion_model_odometry (Probabilistic Robotics table 5.6), translations in metres.
struct OdometryNoise {
  double alpha1, alpha2, alpha3, alpha4;
};

/// The rotation, translation, rotation of an increment and their standard deviations
/// (a backward move is a negative translation).
struct OdometrySplit {
  double rot1, trans, rot2;
  std::array<double, 3> std;
};
OdometrySplit split_odometry(const Pose2& delta, const OdometryNoise& noise);

/// The clusters resampling keeps alive: of the `modes` heaviest clusters within `log_floor` of
/// the heaviest in log weight, each gets at least min(mode_particles, wanted / modes) particles.
struct KeptModes {
  std::size_t modes = 0, mode_particles = 100, wanted = 0;
  double log_floor = 100.0;
};

/// What an update does after weighing: resample when the ESS falls below threshold * n, to
/// KLD-sampling's count of a draw of `high` (kld_count; a fixed n when high <= low), by
/// `sampler`, topped up by the kept modes (clusters of `cells`).
struct ResamplePlan {
  Sampler sampler = Sampler::systematic;
  double threshold = 0.5;
  ClusterCells cells;
  double epsilon = 0.05, z = 2.33;
  std::size_t low = 0, high = 0;
  KeptModes kept;
};

/// Throws std::invalid_argument unless the plan is one: threshold in [0, 1], cells finite and
/// > 0, epsilon and z > 0, low <= high.
void check_plan(const ResamplePlan& plan);

/// What an update did: whether a weight was finite (weigh()), the log of the weighted mean
/// likelihood (when finite), whether it resampled.
struct UpdateResult {
  bool finite = false;
  double log_mean = 0.0;
  bool resampled = false;
};

/// A pose estimate: mean pose, covariance (row-major 3 x 3) of the particles it is made of,
/// their share of the weight and the number of clusters.
struct PoseEstimate {
  std::array<double, 3> pose;
  std::array<double, 9> covariance;
  double weight;
  std::size_t clusters;
};

/// The weighted mean (circular in heading) and covariance (heading differences wrapped) of
/// poses (n x 3) with weights w (n) of any positive scale; of the heaviest cluster when
/// `cluster` (`clusters` is the scratch).
PoseEstimate estimate_pose(const double* poses, const double* w, std::size_t n, bool cluster,
                           const ClusterCells& cells, Clusters& clusters, int threads);

/// estimate_pose of given labels (n, clusters numbered below `clusters`), or of all poses for
/// null labels.
PoseEstimate estimate_of_labels(const double* poses, const double* w, std::size_t n,
                                const std::uint32_t* labels, std::size_t clusters);

/// An angle wrapped into [-pi, pi) (by floor rather than fmod, which does not vectorize; the
/// rounding that could give +pi is folded back).
inline double wrap_angle(double theta) {
  constexpr double kPi = 3.141592653589793, kTwoPi = 6.283185307179586;
  const double m = theta + kPi;
  const double r = m - kTwoPi * std::floor(m * (1.0 / kTwoPi)) - kPi;
  return r >= kPi ? r - kTwoPi : r < -kPi ? r + kTwoPi : r;
}

/// `threads` for a loop over n particles, or 1 when n is too few to be worth waking the pool.
int threads_for(std::size_t n, int threads);

class FilterCore {
 public:
  /// Buffers never written while something else (a numpy view) holds them: a view taken
  /// once stays the state of its time.
  using Buffer = std::shared_ptr<std::vector<double>>;

  explicit FilterCore(std::uint64_t seed);

  std::size_t size() const { return n_; }
  std::uint64_t seed() const { return seed_; }
  /// The streams drawn so far (the next draw takes this one).
  std::uint64_t streams() const { return stream_; }

  /// Particles (n x 3) with uniform weights; headings wrapped.
  void set_particles(const double* poses, std::size_t n);
  /// Weights (n, the particle count), >= 0 with a finite, positive sum; stored normalised.
  void set_weights(const double* w, std::size_t n);
  const Buffer& particles() const { return particles_; }
  const Buffer& weights() const { return weights_; }
  /// Scratch (n) for a sensor kernel's per-particle log-likelihoods, read by weigh().
  double* log_likelihoods();
  double ess() const { return ess_; }

  /// Moves each particle by the increment delta (robot frame), exactly or with noise.
  void predict(const Pose2& delta, int threads);
  void predict(const Pose2& delta, const GaussianNoise& noise, int threads);
  void predict(const Pose2& delta, const OdometryNoise& noise, int threads);

  /// Multiplies the weights by exp(log_likelihoods()) (NaN counting as 0), normalises after
  /// subtracting the largest log weight, and sets ess(). Returns false when no particle had a
  /// finite, positive weight: the weights are then reset to uniform. `log_mean` is the log of
  /// the weighted mean likelihood (when true).
  bool weigh(double* log_mean, int threads);

  /// KLD-sampling's count for a draw of `draw` by sampler s: kld_particles of the cluster
  /// buckets the draw fills (those of the particles it picks).
  std::size_t kld_count(Sampler s, std::size_t draw, const ClusterCells& cells, double epsilon,
                        double z, std::size_t low, std::size_t high, int threads);
  /// Resampling by the plan, its threshold aside: kld_count (when plan.high > plan.low), then
  /// resample. Returns resample()'s answer.
  bool resample(const ResamplePlan& plan, int threads);
  /// weigh(), then resample(plan) when the ESS falls below plan.threshold * n: an update's
  /// work after its sensor kernel in one call, the same results as those calls in turn. On two
  /// threads the particles' clusters are found beside the weighing.
  UpdateResult update(const ResamplePlan& plan, int threads);
  /// A draw of `count` indices (into out) by sampler s, state unchanged.
  void draw_indices(Sampler s, std::size_t count, std::uint32_t* out, int threads);
  /// Replaces the particles by a draw of `count` by sampler s, topped up by the kept modes
  /// (clusters of `cells`). Returns false when the new weights are uniform; true when the kept
  /// modes weighted each particle by its cluster's share.
  bool resample(Sampler s, std::size_t count, const KeptModes& kept, const ClusterCells& cells,
                int threads);
  /// Particles[indices[i]] = poses[i] (m x 3, headings wrapped); their weights become 1 / n and
  /// the weights are normalised again.
  void replace(const std::int64_t* indices, std::size_t m, const double* poses);

  PoseEstimate estimate(bool cluster, const ClusterCells& cells, int threads);

 private:
  std::uint64_t next_stream() { return stream_++; }
  /// `b` resized to `size`, replaced by a new buffer first if a view holds it.
  static double* writable(Buffer& b, std::size_t size);
  void set_uniform_weights();
  /// Clusters of the particles as they are (cached until they change); returns how many.
  std::size_t label(const ClusterCells& cells, int threads);
  /// kld_count's parts: the draw's counts per particle (the next stream), then, with the
  /// particles labelled, KLD-sampling's count of the buckets they fill.
  void draw_counts_of(Sampler s, std::size_t draw, int threads);
  std::size_t kld_of_counts(double epsilon, double z, std::size_t low, std::size_t high);
  /// resample(), `cumulated` as draw() takes it.
  bool resample(Sampler s, std::size_t count, const KeptModes& kept, const ClusterCells& cells,
                int threads, bool cumulated);
  template <class Noise>
  void move(const Pose2& delta, const Noise& noise, int threads);

  std::uint64_t seed_, stream_ = 0;
  std::uint64_t version_ = 0, labelled_ = ~std::uint64_t(0);  // the particles' version, and that of the labels
  ClusterCells labelled_cells_;
  std::size_t labelled_clusters_ = 0;
  std::size_t n_ = 0;
  double ess_ = 0.0;
  bool uniform_ = false;  // all weights 1 / n: weigh() need not take their logs
  Buffer particles_, weights_, spare_particles_, spare_weights_;
  std::vector<double> log_likelihoods_, block_sums_, mass_;
  std::vector<std::uint32_t> indices_, counts_, drawn_, members_, member_start_, extra_;
  std::vector<double> member_weights_;
  std::vector<std::uint8_t> filled_;  // the buckets a KLD draw fills
  Clusters clusters_;
  DrawScratch scratch_;
};

}  // namespace rangelib
