#include "rangelib/filter_core.hpp"

#include "rangelib/counter_rng.hpp"
#include "rangelib/parallel.hpp"
#include "rangelib/sincos.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rangelib {
namespace {

constexpr double kPi = 3.141592653589793;
// Reductions go over fixed blocks, summed in block order: the same bits on any thread count.
constexpr std::size_t kBlock = 4096;
// Particles moved per batch of sine and cosine evaluations.
constexpr std::size_t kBatch = 128;
// Below this many particles a loop runs on the calling thread: waking the pool costs more.
constexpr std::size_t kSerialBelow = 8192;

struct NoNoise {};

std::size_t blocks(std::size_t n) { return (n + kBlock - 1) / kBlock; }

}  // namespace

int threads_for(std::size_t n, int threads) { return n < kSerialBelow ? 1 : threads; }

OdometrySplit split_odometry(const Pose2& delta, const OdometryNoise& a) {
  double trans = std::hypot(delta.x, delta.y);
  double rot1 = trans > 1e-6 ? std::atan2(delta.y, delta.x) : 0.0;  // below it: a turn in place
  if (std::fabs(rot1) > kPi / 2) {  // moving backwards
    rot1 = wrap_angle(rot1 + kPi);
    trans = -trans;
  }
  const double rot2 = wrap_angle(delta.theta - rot1);
  return {rot1, trans, rot2,
          {std::sqrt(a.alpha1 * rot1 * rot1 + a.alpha2 * trans * trans),
           std::sqrt(a.alpha3 * trans * trans + a.alpha4 * (rot1 * rot1 + rot2 * rot2)),
           std::sqrt(a.alpha1 * rot2 * rot2 + a.alpha2 * trans * trans)}};
}

FilterCore::FilterCore(std::uint64_t seed)
    : seed_(seed),
      particles_(std::make_shared<std::vector<double>>()),
      weights_(std::make_shared<std::vector<double>>()),
      spare_particles_(std::make_shared<std::vector<double>>()),
      spare_weights_(std::make_shared<std::vector<double>>()) {}

double* FilterCore::writable(Buffer& b, std::size_t size) {
  if (b.use_count() > 1) b = std::make_shared<std::vector<double>>();
  b->resize(size);
  return b->data();
}

void FilterCore::set_uniform_weights() {
  double* w = writable(spare_weights_, n_);
  std::fill(w, w + n_, 1.0 / double(n_));
  std::swap(weights_, spare_weights_);
  ess_ = double(n_);
  uniform_ = true;
}

void FilterCore::set_particles(const double* poses, std::size_t n) {
  if (n == 0) throw std::invalid_argument("a filter needs at least one particle");
  if (n >= std::numeric_limits<std::uint32_t>::max()) throw std::invalid_argument("too many particles");
  double* p = writable(spare_particles_, 3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    p[3 * i] = poses[3 * i];
    p[3 * i + 1] = poses[3 * i + 1];
    p[3 * i + 2] = wrap_angle(poses[3 * i + 2]);
  }
  std::swap(particles_, spare_particles_);
  n_ = n;
  ++version_;
  set_uniform_weights();
}

void FilterCore::set_weights(const double* w, std::size_t n) {
  if (n != n_)
    throw std::invalid_argument("weights has " + std::to_string(n) + " values for " +
                                std::to_string(n_) + " particles");
  double total = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(w[i] >= 0.0)) throw std::invalid_argument("weights must be >= 0 (and not NaN)");
    total += w[i];
  }
  if (!(total > 0.0 && std::isfinite(total)))
    throw std::invalid_argument("the weights' sum must be finite and > 0");
  double* out = writable(spare_weights_, n);
  double squares = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = w[i] / total;
    squares += out[i] * out[i];
  }
  std::swap(weights_, spare_weights_);
  ess_ = 1.0 / squares;
  uniform_ = false;
}

double* FilterCore::log_likelihoods() {
  log_likelihoods_.resize(n_);
  return log_likelihoods_.data();
}

template <class Noise>
void FilterCore::move(const Pose2& delta, const Noise& noise, int threads) {
  check_threads(threads);
  const std::uint64_t stream = next_stream();
  const double* in = particles_->data();
  double* out = writable(spare_particles_, 3 * n_);
  [[maybe_unused]] std::array<double, 3> scale{};
  [[maybe_unused]] OdometrySplit split{};
  if constexpr (std::is_same_v<Noise, GaussianNoise>) {
    const double t = std::hypot(delta.x, delta.y);
    scale = {noise.sigma_x + noise.k_trans * t, noise.sigma_y + noise.k_trans * t,
             noise.sigma_theta + noise.k_rot * std::fabs(delta.theta)};
  } else if constexpr (std::is_same_v<Noise, OdometryNoise>) {
    split = split_odometry(delta, noise);
  }
  parallel_for(n_, threads_for(n_, threads), [&](std::size_t begin, std::size_t end) {
    double t[3 * kBatch], c[3 * kBatch], s[3 * kBatch], radius[2 * kBatch], d[3 * kBatch];
    for (std::size_t b = begin; b < end; b += kBatch) {
      const std::size_t m = std::min(kBatch, end - b);
      for (std::size_t i = 0; i < m; ++i) t[i] = in[3 * (b + i) + 2];
      if constexpr (std::is_same_v<Noise, NoNoise>) {
        for (std::size_t i = 0; i < m; ++i) d[3 * i] = delta.x, d[3 * i + 1] = delta.y, d[3 * i + 2] = delta.theta;
        sincos_many(t, m, c, s);
      } else {
        box_muller_batch(seed_, stream, b, m, radius, t + m);
        sincos_many(t, 3 * m, c, s);
        for (std::size_t i = 0; i < m; ++i) {
          const double z0 = radius[2 * i] * c[m + 2 * i], z1 = radius[2 * i] * s[m + 2 * i],
                       z2 = radius[2 * i + 1] * c[m + 2 * i + 1];
          if constexpr (std::is_same_v<Noise, GaussianNoise>) {
            d[3 * i] = delta.x + z0 * scale[0];
            d[3 * i + 1] = delta.y + z1 * scale[1];
            d[3 * i + 2] = delta.theta + z2 * scale[2];
          } else {
            d[3 * i] = split.rot1 + z0 * split.std[0];       // rot1_hat, for now
            d[3 * i + 1] = split.trans + z1 * split.std[1];  // trans_hat
            d[3 * i + 2] = split.rot2 + z2 * split.std[2];   // rot2_hat
          }
        }
        if constexpr (std::is_same_v<Noise, OdometryNoise>) {
          for (std::size_t i = 0; i < m; ++i) t[m + i] = d[3 * i];
          sincos_many(t + m, m, c + m, s + m);
          for (std::size_t i = 0; i < m; ++i) {
            const double rot1 = d[3 * i], trans = d[3 * i + 1];
            d[3 * i] = trans * c[m + i];
            d[3 * i + 1] = trans * s[m + i];
            d[3 * i + 2] = rot1 + d[3 * i + 2];
          }
        }
      }
      for (std::size_t i = 0; i < m; ++i) {
        const double* p = in + 3 * (b + i);
        double* q = out + 3 * (b + i);
        q[0] = p[0] + c[i] * d[3 * i] - s[i] * d[3 * i + 1];
        q[1] = p[1] + s[i] * d[3 * i] + c[i] * d[3 * i + 1];
        q[2] = wrap_angle(p[2] + d[3 * i + 2]);
      }
    }
  });
  std::swap(particles_, spare_particles_);
  ++version_;
}

void FilterCore::predict(const Pose2& delta, int threads) { move(delta, NoNoise{}, threads); }
void FilterCore::predict(const Pose2& delta, const GaussianNoise& noise, int threads) {
  move(delta, noise, threads);
}
void FilterCore::predict(const Pose2& delta, const OdometryNoise& noise, int threads) {
  move(delta, noise, threads);
}

bool FilterCore::weigh(double* log_mean, int threads) {
  check_threads(threads);
  log_likelihoods_.resize(n_);
  double* lw = log_likelihoods_.data();
  const double* w = weights_->data();
  const std::size_t nb = blocks(n_);
  block_sums_.resize(nb);
  const double log_uniform = -std::log(double(n_));
  parallel_for(nb, threads_for(n_, threads), [&](std::size_t b0, std::size_t b1) {
    for (std::size_t b = b0; b < b1; ++b) {
      double best = -std::numeric_limits<double>::infinity();
      for (std::size_t i = b * kBlock; i < std::min(n_, (b + 1) * kBlock); ++i) {
        // The weights carry over when the last update kept them.
        double v = lw[i] + (uniform_ ? log_uniform : std::log(w[i]));
        if (v != v) v = -std::numeric_limits<double>::infinity();
        lw[i] = v;
        best = std::max(best, v);
      }
      block_sums_[b] = best;
    }
  });
  const double best = *std::max_element(block_sums_.begin(), block_sums_.end());
  if (!std::isfinite(best)) {
    set_uniform_weights();
    return false;
  }
  double* out = writable(spare_weights_, n_);
  parallel_for(nb, threads_for(n_, threads), [&](std::size_t b0, std::size_t b1) {
    for (std::size_t b = b0; b < b1; ++b) {
      double sum = 0.0;
      for (std::size_t i = b * kBlock; i < std::min(n_, (b + 1) * kBlock); ++i) sum += out[i] = std::exp(lw[i] - best);
      block_sums_[b] = sum;
    }
  });
  double total = 0.0;
  for (const double s : block_sums_) total += s;
  const double inverse = 1.0 / total;
  parallel_for(nb, threads_for(n_, threads), [&](std::size_t b0, std::size_t b1) {
    for (std::size_t b = b0; b < b1; ++b) {
      double squares = 0.0;
      for (std::size_t i = b * kBlock; i < std::min(n_, (b + 1) * kBlock); ++i) {
        out[i] *= inverse;
        squares += out[i] * out[i];
      }
      block_sums_[b] = squares;
    }
  });
  double squares = 0.0;
  for (const double s : block_sums_) squares += s;
  std::swap(weights_, spare_weights_);
  ess_ = 1.0 / squares;
  uniform_ = false;
  *log_mean = best + std::log(total);
  return true;
}

}  // namespace rangelib
