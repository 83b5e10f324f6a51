#include "rangelib/resampling.hpp"

#include "rangelib/counter_rng.hpp"
#include "rangelib/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rangelib {
namespace {

/// Normalised cumulative weights, the last exactly 1 (rounding must leave no position past it).
void cumulate(const double* w, std::size_t m, std::vector<double>& c) {
  if (m == 0) throw std::invalid_argument("cannot draw from no particles");
  if (m >= std::numeric_limits<std::uint32_t>::max())
    throw std::invalid_argument("too many particles to draw from");
  c.resize(m);
  double total = 0.0;
  for (std::size_t j = 0; j < m; ++j) {
    if (!(w[j] >= 0.0)) throw std::invalid_argument("weights must be >= 0 (and not NaN)");
    total += w[j];
    c[j] = total;
  }
  if (!(total > 0.0 && std::isfinite(total)))
    throw std::invalid_argument("the weights' sum must be finite and > 0");
  for (std::size_t j = 0; j < m; ++j) c[j] /= total;
  c[m - 1] = 1.0;
}

/// Index of each sorted position(i), i < n, by one merge walk over the cumulative weights.
template <class Position>
void walk(const std::vector<double>& c, std::size_t n, Position&& position, std::uint32_t* out) {
  const std::size_t last = c.size() - 1;
  std::size_t j = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double p = position(i);
    while (j < last && c[j] <= p) ++j;
    out[i] = std::uint32_t(j);
  }
}

void multinomial(const std::vector<double>& c, std::size_t n, std::uint64_t seed,
                 std::uint64_t stream, std::uint32_t* out, int threads) {
  const std::size_t last = c.size() - 1;
  parallel_for(n, threads, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const double p = sampler_uniform(seed, stream, i);
      out[i] = std::uint32_t(std::min<std::size_t>(std::upper_bound(c.begin(), c.end(), p) - c.begin(), last));
    }
  });
}

/// below[j] = how many systematic positions (u + i) / n lie below c[j], in O(m): ceil(c n - u),
/// clipped to [0, n], in a loop that vectorizes. The roundings of c n - u and of the positions
/// are each below n 2^-51, so that count is exact wherever c n - u is farther than n 2^-48 from
/// an integer; the rare one that is not is counted step by step from there.
void systematic_below(const std::vector<double>& c, std::size_t n, double u,
                      std::vector<std::uint64_t>& below, int threads) {
  const double count = double(n), tolerance = count * 0x1p-48;
  const auto position = [&](std::uint64_t i) { return (u + double(i)) / count; };
  below.resize(c.size());
  const double* __restrict cw = c.data();
  std::uint64_t* __restrict out = below.data();
  parallel_for(c.size(), c.size() < 8192 ? 1 : threads, [&](std::size_t begin, std::size_t end) {
    constexpr std::size_t kRun = 256;
    std::int64_t near[kRun];
    for (std::size_t first = begin; first < end; first += kRun) {
      const std::size_t last = std::min(end, first + kRun);
      for (std::size_t j = first; j < last; ++j) {
        const double x = cw[j] * count - u, up = std::ceil(x);
        out[j] = std::uint64_t(std::min(std::max(up, 0.0), count));
        near[j - first] = up - x <= tolerance || x - (up - 1.0) <= tolerance ? 1 : 0;
      }
      for (std::size_t j = first; j < last; ++j) {
        if (!near[j - first]) continue;
        std::uint64_t b = below[j];
        while (b > 0 && position(b - 1) >= c[j]) --b;
        while (b < n && position(b) < c[j]) ++b;
        below[j] = b;
      }
    }
  });
}

/// Counts per particle from below (positions past the last interval, by rounding, go to it).
void counts_from_below(const std::vector<std::uint64_t>& below, std::size_t n, std::uint32_t* counts) {
  const std::size_t m = below.size();
  counts[0] = std::uint32_t(below[0]);
  for (std::size_t j = 1; j < m; ++j) counts[j] = std::uint32_t(below[j] - below[j - 1]);  // vectorizes
  counts[m - 1] += std::uint32_t(n - below[m - 1]);
}

}  // namespace

Sampler sampler_named(const std::string& name) {
  if (name == "multinomial") return Sampler::multinomial;
  if (name == "systematic") return Sampler::systematic;
  if (name == "stratified") return Sampler::stratified;
  if (name == "residual") return Sampler::residual;
  throw std::invalid_argument("unknown resampler '" + name +
                              "'; choose one of multinomial, residual, stratified, systematic");
}

double sampler_uniform(std::uint64_t seed, std::uint64_t stream, std::size_t i) {
  return uniforms53(seed, stream, i / 2)[i % 2];
}

void draw(Sampler s, const double* w, std::size_t m, std::size_t n, std::uint64_t seed,
          std::uint64_t stream, std::uint32_t* out, DrawScratch& scratch, int threads, bool cumulated) {
  check_threads(threads);
  if (!cumulated) cumulate(w, m, scratch.cumulative);
  const std::vector<double>& c = scratch.cumulative;
  if (n == 0) return;
  switch (s) {
    case Sampler::multinomial:
      multinomial(c, n, seed, stream, out, threads);
      return;
    case Sampler::systematic: {
      // Position i picks the number of particles j with below[j] <= i (the last past them all,
      // by rounding): a histogram of below and its running sum, with no search and no branch.
      systematic_below(c, n, sampler_uniform(seed, stream, 0), scratch.below, threads);
      std::vector<std::uint32_t>& ends = scratch.ends;
      ends.assign(n + 1, 0);
      for (std::size_t j = 0; j < m; ++j) ++ends[scratch.below[j]];
      std::uint32_t picked = 0;
      for (std::size_t i = 0; i < n; ++i) {
        picked += ends[i];
        out[i] = std::min(picked, std::uint32_t(m - 1));
      }
      return;
    }
    case Sampler::stratified:
      walk(c, n, [&](std::size_t i) { return (sampler_uniform(seed, stream, i) + double(i)) / double(n); }, out);
      return;
    case Sampler::residual: {
      std::size_t k = 0;
      scratch.residual.resize(m);
      double total = 0.0;
      for (std::size_t j = 0; j < m; ++j) total += w[j];
      for (std::size_t j = 0; j < m; ++j) {
        const double share = double(n) * (w[j] / total);  // n w_j of the normalised weights
        const double copies = std::min(std::floor(share), double(n - k));
        for (std::size_t r = 0; r < std::size_t(copies); ++r) out[k++] = std::uint32_t(j);
        scratch.residual[j] = std::max(0.0, share - copies);
      }
      if (k == n) return;
      cumulate(scratch.residual.data(), m, scratch.residual);  // in place: w's stay in scratch.cumulative
      multinomial(scratch.residual, n - k, seed, stream, out + k, threads);
      return;
    }
  }
}

void draw_counts(Sampler s, const double* w, std::size_t m, std::size_t n, std::uint64_t seed,
                 std::uint64_t stream, std::uint32_t* counts, DrawScratch& scratch, int threads) {
  if (s == Sampler::systematic) {
    cumulate(w, m, scratch.cumulative);
    systematic_below(scratch.cumulative, n, sampler_uniform(seed, stream, 0), scratch.below, threads);
    counts_from_below(scratch.below, n, counts);
    return;
  }
  scratch.indices.resize(n);
  draw(s, w, m, n, seed, stream, scratch.indices.data(), scratch, threads);
  std::fill(counts, counts + m, 0u);
  for (std::size_t i = 0; i < n; ++i) ++counts[scratch.indices[i]];
}

}  // namespace rangelib
