// FilterCore's resampling (KLD-sampling's count, the kept modes) and pose estimate.
#include "rangelib/filter_core.hpp"

#include "rangelib/parallel.hpp"
#include "rangelib/sincos.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace rangelib {
namespace {

/// out[label(k)] += value(k) for every k < n, each run of one label summed in a register first
/// (resampled copies sit together, a draw's indices come sorted): adding to memory each time
/// waits on the store before.
template <class Label, class Value, class T>
void add_in_runs(std::size_t n, Label&& label, Value&& value, std::vector<T>& out) {
  if (n == 0) return;
  std::uint32_t current = label(0);
  T run = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (label(k) != current) {
      out[current] += run;
      current = label(k), run = 0;
    }
    run += value(k);
  }
  out[current] += run;
}

/// counts[labels[indices[k]]] += 1 for every k (counts sized and zeroed by the caller).
void count_labels(const std::vector<std::uint32_t>& indices, const std::uint32_t* labels,
                  std::vector<std::uint32_t>& counts) {
  add_in_runs(indices.size(), [&](std::size_t k) { return labels[indices[k]]; },
              [](std::size_t) { return 1u; }, counts);
}

/// mass[labels[i]] += w[i] for every i < n.
void add_by_label(const double* w, const std::uint32_t* labels, std::size_t n, std::vector<double>& mass) {
  add_in_runs(n, [&](std::size_t i) { return labels[i]; }, [&](std::size_t i) { return w[i]; }, mass);
}

}  // namespace

std::size_t FilterCore::label(const ClusterCells& cells, int threads) {
  if (labelled_ != version_ || labelled_cells_.xy != cells.xy || labelled_cells_.theta != cells.theta) {
    labelled_clusters_ = clusters_.label(particles_->data(), n_, cells, threads_for(n_, threads));
    labelled_ = version_;
    labelled_cells_ = cells;
  }
  return labelled_clusters_;
}

std::size_t FilterCore::kld_count(Sampler s, std::size_t draw, const ClusterCells& cells,
                                  double epsilon, double z, std::size_t low, std::size_t high,
                                  int threads) {
  check_threads(threads);
  if (n_ == 0) throw std::invalid_argument("the filter has no particles");
  draw_counts_of(s, draw, threads);
  label(cells, threads);
  return kld_of_counts(epsilon, z, low, high);
}

void FilterCore::draw_counts_of(Sampler s, std::size_t draw, int threads) {
  counts_.resize(n_);
  draw_counts(s, weights_->data(), n_, draw, seed_, next_stream(), counts_.data(), scratch_, threads);
}

std::size_t FilterCore::kld_of_counts(double epsilon, double z, std::size_t low, std::size_t high) {
  const std::vector<std::uint32_t>& bucket_of = clusters_.bucket_of();
  const std::size_t buckets = clusters_.buckets();
  // The buckets the draw fills: a mark in each drawn particle's, in a spare slot for the others.
  // Stores alone, so that no particle waits on the one before: a sum per bucket did whenever
  // neighbours shared a bucket, and a sum per run of one (or a test of whether drawn) mispredicted
  // once the motion noise had spread resampled copies over neighbouring buckets.
  filled_.assign(buckets + 1, 0);
  const std::uint32_t* drawn = counts_.data();
  const std::uint32_t* bucket = bucket_of.data();
  std::uint8_t* filled = filled_.data();
  const std::uint32_t spare = std::uint32_t(buckets);
  for (std::size_t i = 0, n = n_; i < n; ++i) {  // a select by mask: the compiler made ?: a branch
    const std::uint32_t mask = 0u - std::uint32_t(drawn[i] != 0);
    filled[(bucket[i] & mask) | (spare & ~mask)] = 1;
  }
  const std::size_t bins = std::size_t(std::count(filled_.begin(), filled_.end() - 1, std::uint8_t(1)));
  return kld_particles(bins, epsilon, z, low, high);
}

void FilterCore::draw_indices(Sampler s, std::size_t count, std::uint32_t* out, int threads) {
  if (n_ == 0) throw std::invalid_argument("the filter has no particles");
  draw(s, weights_->data(), n_, count, seed_, next_stream(), out, scratch_, threads);
}

bool FilterCore::resample(Sampler s, std::size_t count, const KeptModes& kept,
                          const ClusterCells& cells, int threads) {
  return resample(s, count, kept, cells, threads, false);
}

bool FilterCore::resample(Sampler s, std::size_t count, const KeptModes& kept,
                          const ClusterCells& cells, int threads, bool cumulated) {
  check_threads(threads);
  if (n_ == 0) throw std::invalid_argument("the filter has no particles");
  if (count == 0) throw std::invalid_argument("resampling needs a count >= 1");
  if (count >= std::numeric_limits<std::uint32_t>::max()) throw std::invalid_argument("too many particles");
  const double* w = weights_->data();
  indices_.resize(count);
  draw(s, w, n_, count, seed_, next_stream(), indices_.data(), scratch_, threads_for(count, threads), cumulated);
  bool weighted = false;
  std::size_t clusters = 0;
  if (kept.modes > 0) {
    clusters = label(cells, threads);
    const std::vector<std::uint32_t>& labels = clusters_.labels();
    mass_.assign(clusters, 0.0);
    add_by_label(w, labels.data(), n_, mass_);
    // The heaviest clusters, ties to the lower label; those within log_floor of the first.
    members_.resize(clusters);
    std::iota(members_.begin(), members_.end(), 0u);
    const std::size_t top = std::min(kept.modes, clusters);
    std::partial_sort(members_.begin(), members_.begin() + top, members_.end(),
                      [&](std::uint32_t a, std::uint32_t b) { return mass_[a] > mass_[b] || (mass_[a] == mass_[b] && a < b); });
    std::vector<std::uint32_t> heaviest(members_.begin(), members_.begin() + top);
    const double floor = std::log(mass_[heaviest[0]]) - kept.log_floor;
    drawn_.assign(clusters, 0);
    count_labels(indices_, labels.data(), drawn_);
    const std::size_t quota = std::min(kept.mode_particles, kept.wanted / kept.modes);
    const auto short_of_quota = [&](std::uint32_t c) { return std::log(mass_[c]) >= floor && drawn_[c] < quota; };
    extra_.clear();
    if (std::any_of(heaviest.begin(), heaviest.end(), short_of_quota)) {
      // The members of each cluster in index order (a counting sort), only when one is topped up.
      member_start_.assign(clusters + 1, 0);
      for (std::size_t i = 0; i < n_; ++i) ++member_start_[labels[i] + 1];
      std::partial_sum(member_start_.begin(), member_start_.end(), member_start_.begin());
      members_.resize(n_);
      counts_.assign(member_start_.begin(), member_start_.end() - 1);
      for (std::size_t i = 0; i < n_; ++i) members_[counts_[labels[i]]++] = std::uint32_t(i);
    }
    for (const std::uint32_t c : heaviest) {
      if (!short_of_quota(c)) continue;
      const std::size_t missing = quota - drawn_[c], first = member_start_[c];
      const std::size_t size = member_start_[c + 1] - first;
      member_weights_.resize(size);
      for (std::size_t k = 0; k < size; ++k) member_weights_[k] = w[members_[first + k]];
      const std::size_t start = extra_.size();
      extra_.resize(start + missing);
      draw(s, member_weights_.data(), size, missing, seed_, next_stream(), extra_.data() + start, scratch_, threads);
      for (std::size_t k = start; k < extra_.size(); ++k) extra_[k] = members_[first + extra_[k]];
    }
    weighted = !extra_.empty();
    indices_.insert(indices_.end(), extra_.begin(), extra_.end());
  }
  const std::size_t total = indices_.size();
  const double* in = particles_->data();
  double* out = writable(spare_particles_, 3 * total);
  parallel_for(total, threads_for(total, threads), [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      const double* p = in + 3 * std::size_t(indices_[k]);
      out[3 * k] = p[0], out[3 * k + 1] = p[1], out[3 * k + 2] = p[2];
    }
  });
  double* nw = writable(spare_weights_, total);
  if (weighted) {  // each cluster's particles share its weight equally
    const std::vector<std::uint32_t>& labels = clusters_.labels();
    drawn_.assign(clusters, 0);
    count_labels(indices_, labels.data(), drawn_);
    double sum = 0.0;
    for (std::size_t k = 0; k < total; ++k) {
      const std::uint32_t c = labels[indices_[k]];
      sum += nw[k] = mass_[c] / double(drawn_[c]);
    }
    for (std::size_t k = 0; k < total; ++k) nw[k] /= sum;
  } else {
    std::fill(nw, nw + total, 1.0 / double(total));
  }
  std::swap(particles_, spare_particles_);
  std::swap(weights_, spare_weights_);
  uniform_ = !weighted;
  n_ = total;
  ++version_;
  return weighted;
}

void check_plan(const ResamplePlan& plan) {
  if (!(plan.threshold >= 0.0 && plan.threshold <= 1.0)) throw std::invalid_argument("threshold must be in [0, 1]");
  check_cells(plan.cells);
  if (!(plan.epsilon > 0 && plan.z > 0)) throw std::invalid_argument("kld epsilon and z must be > 0");
  if (plan.low > plan.high) throw std::invalid_argument("kld low must be <= high");
}

bool FilterCore::resample(const ResamplePlan& plan, int threads) {
  const bool counted = plan.high > plan.low;  // a count's draw leaves the weights cumulated
  const std::size_t count =
      counted ? kld_count(plan.sampler, plan.high, plan.cells, plan.epsilon, plan.z, plan.low, plan.high, threads)
              : n_;
  return resample(plan.sampler, count, plan.kept, plan.cells, threads, counted);
}

UpdateResult FilterCore::update(const ResamplePlan& plan, int threads) {
  check_threads(threads);
  UpdateResult r;
  const bool counted = plan.high > plan.low;  // a count's draw leaves the weights cumulated
  const auto weigh_and_draw = [&](int t) {
    r.finite = weigh(&r.log_mean, t);
    r.resampled = ess_ < plan.threshold * double(n_);
    if (r.resampled && counted) draw_counts_of(plan.sampler, plan.high, t);
  };
  // The clusters a count or the kept modes need depend on the particles alone. On two threads
  // they are found on one while the other weighs and draws the count's sample: split in two,
  // each of these short passes gained little (a 10,000-particle update took as long on two
  // threads as on one). With more threads each pass splits further, and they run in turn.
  const bool clusters = plan.threshold > 0 && (counted || plan.kept.modes > 0);
  if (clusters && thread_count(threads, n_) == 2 && threads_for(n_, 2) == 2) {
    parallel_for(2, 2, [&](std::size_t begin, std::size_t end) {
      for (std::size_t task = begin; task < end; ++task)
        task == 0 ? weigh_and_draw(1) : void(label(plan.cells, 1));
    });
  } else {
    weigh_and_draw(threads);
  }
  if (r.resampled) {
    if (counted) label(plan.cells, threads);  // found above, unless no second thread did
    const std::size_t count = counted ? kld_of_counts(plan.epsilon, plan.z, plan.low, plan.high) : n_;
    resample(plan.sampler, count, plan.kept, plan.cells, threads, counted);
  }
  return r;
}

void FilterCore::replace(const std::int64_t* indices, std::size_t m, const double* poses) {
  for (std::size_t k = 0; k < m; ++k)
    if (indices[k] < 0 || std::size_t(indices[k]) >= n_)
      throw std::out_of_range("particle index " + std::to_string(indices[k]) + " out of range");
  double* p = writable(spare_particles_, 3 * n_);
  std::copy(particles_->begin(), particles_->end(), p);
  double* w = writable(spare_weights_, n_);
  std::copy(weights_->begin(), weights_->end(), w);
  for (std::size_t k = 0; k < m; ++k) {
    double* q = p + 3 * indices[k];
    q[0] = poses[3 * k], q[1] = poses[3 * k + 1], q[2] = wrap_angle(poses[3 * k + 2]);
    w[indices[k]] = 1.0 / double(n_);  // a random particle weighs as much as an average one
  }
  double sum = 0.0;
  for (std::size_t i = 0; i < n_; ++i) sum += w[i];
  for (std::size_t i = 0; i < n_; ++i) w[i] /= sum;
  std::swap(particles_, spare_particles_);
  std::swap(weights_, spare_weights_);
  uniform_ = false;
  ++version_;
}

PoseEstimate FilterCore::estimate(bool cluster, const ClusterCells& cells, int threads) {
  if (n_ == 0) throw std::invalid_argument("the filter has no particles");
  if (!cluster) return estimate_pose(particles_->data(), weights_->data(), n_, false, cells, clusters_, threads);
  const std::size_t count = label(cells, threads);
  return estimate_of_labels(particles_->data(), weights_->data(), n_, clusters_.labels().data(), count);
}

PoseEstimate estimate_of_labels(const double* poses, const double* w, std::size_t n,
                                const std::uint32_t* labels, std::size_t clusters) {
  std::vector<double> mass(std::max<std::size_t>(clusters, 1), 0.0);
  double all = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    mass[labels ? labels[i] : 0] += w[i];
    all += w[i];
  }
  if (!(all > 0.0 && std::isfinite(all))) throw std::invalid_argument("the weights' sum must be finite and > 0");
  const std::uint32_t best = std::uint32_t(std::max_element(mass.begin(), mass.end()) - mass.begin());
  const auto member = [&](std::size_t i) { return !labels || labels[i] == best; };
  double sx = 0.0, sy = 0.0, ss = 0.0, sc = 0.0;
  constexpr std::size_t kBatch = 256;
  double t[kBatch], c[kBatch], s[kBatch], v[kBatch];
  const double inverse = 1.0 / mass[best];
  for (std::size_t b = 0; b < n; b += kBatch) {
    std::size_t m = 0;
    for (std::size_t i = b; i < std::min(n, b + kBatch); ++i) {
      if (!member(i)) continue;
      const double wi = w[i] * inverse;
      sx += wi * poses[3 * i], sy += wi * poses[3 * i + 1];
      v[m] = wi, t[m++] = poses[3 * i + 2];
    }
    sincos_many(t, m, c, s);
    for (std::size_t k = 0; k < m; ++k) ss += v[k] * s[k], sc += v[k] * c[k];
  }
  PoseEstimate e{{sx, sy, wrap_angle(std::atan2(ss, sc))}, {}, mass[best] / all, labels ? clusters : 1};
  for (std::size_t i = 0; i < n; ++i) {
    if (!member(i)) continue;
    const double wi = w[i] * inverse;
    const double d[3] = {poses[3 * i] - e.pose[0], poses[3 * i + 1] - e.pose[1], wrap_angle(poses[3 * i + 2] - e.pose[2])};
    for (int r = 0; r < 3; ++r)
      for (int q = r; q < 3; ++q) e.covariance[3 * r + q] += wi * d[r] * d[q];
  }
  for (int r = 0; r < 3; ++r)
    for (int q = 0; q < r; ++q) e.covariance[3 * r + q] = e.covariance[3 * q + r];
  return e;
}

PoseEstimate estimate_pose(const double* poses, const double* w, std::size_t n, bool cluster,
                           const ClusterCells& cells, Clusters& clusters, int threads) {
  if (n == 0) throw std::invalid_argument("no particles to estimate from");
  if (!cluster) return estimate_of_labels(poses, w, n, nullptr, 1);
  const std::size_t count = clusters.label(poses, n, cells, threads);
  return estimate_of_labels(poses, w, n, clusters.labels().data(), count);
}

}  // namespace rangelib
