#include "rangelib/filter_core.hpp"

#include "rangelib/counter_rng.hpp"
#include "rangelib/parallel.hpp"
#include "rangelib/sincos.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

namespace rangelib {
namespace {

constexpr double kPi = 3.141592653589793;
// Reductions go over fixed blocks, summed in block order: the same bits on any thread count.
constexpr std::size_t kBlock = 4096;
// Particles moved per batch of random numbers, sine and cosine evaluations.
constexpr std::size_t kBatch = kBoxMullerBatch;
// Below this many particles a loop runs on the calling thread: waking the pool costs more.
constexpr std::size_t kSerialBelow = 8192;

struct NoNoise {};

std::size_t blocks(std::size_t n) { return (n + kBlock - 1) / kBlock; }

// Reductions in kLanes interleaved partial results, combined in lane order: a loop that
// vectorizes, and the same bits on any machine and thread count.
constexpr std::size_t kLanes = 8;

/// The sum of term(i) for i in [first, last).
template <class Term>
double lane_sum(std::size_t first, std::size_t last, Term&& term) {
  double s[kLanes] = {};
  std::size_t i = first;
  for (; i + kLanes <= last; i += kLanes)
    for (std::size_t l = 0; l < kLanes; ++l) s[l] += term(i + l);
  for (std::size_t l = 0; i < last; ++i, ++l) s[l] += term(i);
  double total = 0.0;
  for (const double v : s) total += v;
  return total;
}

/// The largest of v[first, last), each NaN among them made -inf first (in v).
double lane_max(double* v, std::size_t first, std::size_t last) {
  constexpr double kLow = -std::numeric_limits<double>::infinity();
  double m[kLanes] = {kLow, kLow, kLow, kLow, kLow, kLow, kLow, kLow};
  std::size_t i = first;
  for (; i + kLanes <= last; i += kLanes)
    for (std::size_t l = 0; l < kLanes; ++l) {
      const double x = v[i + l] == v[i + l] ? v[i + l] : kLow;
      v[i + l] = x;
      m[l] = m[l] > x ? m[l] : x;
    }
  for (std::size_t l = 0; i < last; ++i, ++l) {
    const double x = v[i] == v[i] ? v[i] : kLow;
    v[i] = x;
    m[l] = m[l] > x ? m[l] : x;
  }
  return *std::max_element(m, m + kLanes);
}

/// exp(x) for x <= 0, 0 below -708 (where e^x nears the smallest normal double) and for NaN, in
/// a loop the compiler vectorizes (only + - * and bit operations; the C library's exp is a
/// call per value): x = k ln 2 + r, |r| <= ln 2 / 2 (ln 2 in two parts, the first of 32 bits,
/// so k * part is exact), e^r by its Taylor series to r^13 (the next term is below 5e-18), times 2^k.
inline double exp_nonpositive(double x) {
  constexpr double kLog2e = 1.4426950408889634, kRound = 0x1.8p52;
  constexpr double kLn2Hi = 0x1.62e42feep-1, kLn2Lo = 0x1.a39ef35793c76p-33;
  const bool live = x >= -708.0;  // false for NaN and -inf
  const double v = live ? x : 0.0;
  const double q = (v * kLog2e + kRound) - kRound;  // round(v / ln 2), in [-1022, 0]
  const double r = (v - q * kLn2Hi) - q * kLn2Lo;
  const double e =
      1.0 + r * (1.0 + r * (1.0 / 2 + r * (1.0 / 6 + r * (1.0 / 24 + r * (1.0 / 120 + r * (1.0 / 720 +
      r * (1.0 / 5040 + r * (1.0 / 40320 + r * (1.0 / 362880 + r * (1.0 / 3628800 + r * (1.0 / 39916800 +
      r * (1.0 / 479001600 + r * (1.0 / 6227020800.0)))))))))))));
  const std::uint64_t bits = std::uint64_t(std::int64_t(q) + 1023) << 52;
  double scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return live ? e * scale : 0.0;
}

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
  // The Gaussian model's increment turns by the heading; the odometry model's particle moves
  // trans_hat along heading + rot1_hat (table 5.6): one sine and cosine, of that, once drawn.
  constexpr bool odometry = std::is_same_v<Noise, OdometryNoise>;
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
        const std::size_t first = odometry ? m : 0;  // the heading's sine and cosine, or not
        sincos_many(t + first, 3 * m - first, c + first, s + first);
        for (std::size_t i = 0; i < m; ++i) {
          const double z0 = radius[2 * i] * c[m + 2 * i], z1 = radius[2 * i] * s[m + 2 * i],
                       z2 = radius[2 * i + 1] * c[m + 2 * i + 1];
          if constexpr (odometry) {
            d[3 * i] = split.rot1 + z0 * split.std[0];       // rot1_hat
            d[3 * i + 1] = split.trans + z1 * split.std[1];  // trans_hat
            d[3 * i + 2] = split.rot2 + z2 * split.std[2];   // rot2_hat
          } else {
            d[3 * i] = delta.x + z0 * scale[0];
            d[3 * i + 1] = delta.y + z1 * scale[1];
            d[3 * i + 2] = delta.theta + z2 * scale[2];
          }
        }
      }
      if constexpr (odometry) {
        for (std::size_t i = 0; i < m; ++i) t[i] += d[3 * i];
        sincos_many(t, m, c, s);
        for (std::size_t i = 0; i < m; ++i) {
          const double* p = in + 3 * (b + i);
          double* q = out + 3 * (b + i);
          q[0] = p[0] + d[3 * i + 1] * c[i];
          q[1] = p[1] + d[3 * i + 1] * s[i];
          q[2] = wrap_angle(p[2] + (d[3 * i] + d[3 * i + 2]));
        }
      } else {
        for (std::size_t i = 0; i < m; ++i) {
          const double* p = in + 3 * (b + i);
          double* q = out + 3 * (b + i);
          q[0] = p[0] + c[i] * d[3 * i] - s[i] * d[3 * i + 1];
          q[1] = p[1] + s[i] * d[3 * i] + c[i] * d[3 * i + 1];
          q[2] = wrap_angle(p[2] + d[3 * i + 2]);
        }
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
  const bool uniform = uniform_;
  const auto block = [&](std::size_t b) { return std::make_pair(b * kBlock, std::min(n_, (b + 1) * kBlock)); };
  parallel_for(nb, threads_for(n_, threads), [&](std::size_t b0, std::size_t b1) {
    for (std::size_t b = b0; b < b1; ++b) {
      const auto [first, last] = block(b);
      if (uniform) {
        for (std::size_t i = first; i < last; ++i) lw[i] += log_uniform;
      } else {  // the weights carry over when the last update kept them
        for (std::size_t i = first; i < last; ++i) lw[i] += std::log(w[i]);
      }
      block_sums_[b] = lane_max(lw, first, last);  // NaN made -inf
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
      const auto [first, last] = block(b);
      for (std::size_t i = first; i < last; ++i) out[i] = exp_nonpositive(lw[i] - best);  // NaN: 0
      block_sums_[b] = lane_sum(first, last, [&](std::size_t i) { return out[i]; });
    }
  });
  double total = 0.0;
  for (const double s : block_sums_) total += s;
  const double inverse = 1.0 / total;
  parallel_for(nb, threads_for(n_, threads), [&](std::size_t b0, std::size_t b1) {
    for (std::size_t b = b0; b < b1; ++b) {
      const auto [first, last] = block(b);
      for (std::size_t i = first; i < last; ++i) out[i] *= inverse;
      block_sums_[b] = lane_sum(first, last, [&](std::size_t i) { return out[i] * out[i]; });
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
