// The batched queries, written once for every method: world -> grid conversion, clipping to the
// grid, the maximum range, non-finite queries, the beam fan and the fused sensor model.
#pragma once

#include "rangelib/grid.hpp"
#include "rangelib/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

namespace rangelib {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Range in cells of the grid ray from (x, y) along the unit direction (dx, dy) at grid heading
/// theta, capped at the method's maximum range. A ray that starts outside the closed grid
/// rectangle is first clipped to it (the world outside the grid is empty), so a method only
/// ever sees rays that start inside the grid; each method stops where its ray leaves it.
template <class M>
double cast_grid(const M& m, double x, double y, double dx, double dy, double theta) {
  const double w = m.grid().width(), h = m.grid().height(), max_cells = m.max_cells();
  if (x >= 0.0 && x <= w && y >= 0.0 && y <= h)  // starts inside: the method stops at the edge
    return std::min(max_cells, m.cast(Ray{x, y, dx, dy, theta}, max_cells));
  // Slab clipping of the ray to [0, w] x [0, h].
  double t0 = 0.0, t1 = max_cells;
  const auto clip = [&](double p, double d, double hi) {
    if (d == 0.0) return p >= 0.0 && p <= hi;
    const double inv = 1.0 / d;
    double a = -p * inv, b = (hi - p) * inv;
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
    return true;
  };
  if (!clip(x, dx, w) || !clip(y, dy, h) || !(t0 <= t1)) return max_cells;
  const Ray ray{x + t0 * dx, y + t0 * dy, dx, dy, theta};
  return std::min(max_cells, t0 + m.cast(ray, t1 - t0));
}

/// Range in metres of one world ray; NaN for a non-finite query.
template <class M>
double cast_world(const M& m, double x, double y, double theta) {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(theta)) return kNaN;
  const OccupancyGrid& g = m.grid();
  const Eigen::Vector2d p = g.world_to_grid({x, y});
  const double a = g.world_to_grid_angle(theta);
  return cast_grid(m, p.x(), p.y(), std::cos(a), std::sin(a), a) * g.resolution();
}

/// Beam angles relative to the sensor heading, with their cosines and sines computed once per
/// batch so that a fan of K beams costs one sincos per pose, not K.
struct BeamFan {
  explicit BeamFan(const double* angles, std::size_t k) : angle(angles, angles + k), c(k), s(k) {
    for (std::size_t i = 0; i < k; ++i) {
      c[i] = std::cos(angle[i]);
      s[i] = std::sin(angle[i]);
    }
  }
  std::size_t size() const { return angle.size(); }
  std::vector<double> angle, c, s;
};

/// Calls sink(i, range_metres) for each beam of the fan from one world pose (NaN everywhere
/// for a non-finite pose or angle).
template <class M, class Sink>
void cast_fan(const M& m, const Pose2& pose, const BeamFan& fan, Sink&& sink) {
  const std::size_t k = fan.size();
  if (!std::isfinite(pose.x) || !std::isfinite(pose.y) || !std::isfinite(pose.theta)) {
    for (std::size_t i = 0; i < k; ++i) sink(i, kNaN);
    return;
  }
  const OccupancyGrid& g = m.grid();
  const Eigen::Vector2d p = g.world_to_grid({pose.x, pose.y});
  const double a = g.world_to_grid_angle(pose.theta), ca = std::cos(a), sa = std::sin(a);
  for (std::size_t i = 0; i < k; ++i) {
    if (!std::isfinite(fan.angle[i])) {
      sink(i, kNaN);
      continue;
    }
    const double dx = ca * fan.c[i] - sa * fan.s[i], dy = sa * fan.c[i] + ca * fan.s[i];
    sink(i, cast_grid(m, p.x(), p.y(), dx, dy, a + fan.angle[i]) * g.resolution());
  }
}

inline Pose2 pose_at(const double* poses, std::size_t i) {
  return {poses[3 * i], poses[3 * i + 1], poses[3 * i + 2]};
}

/// out[i] = range of the ray poses[i] = (x, y, theta), for i < n.
template <class M, class T>
void calc_range_many(const M& m, const double* poses, std::size_t n, T* out, int threads) {
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const Pose2 p = pose_at(poses, i);
      out[i] = T(cast_world(m, p.x, p.y, p.theta));
    }
  });
}

/// out[i * k + j] = range from poses[i] at heading poses[i].theta + angles[j].
template <class M, class T>
void calc_range_repeat_angles(const M& m, const double* poses, std::size_t n, const double* angles,
                              std::size_t k, T* out, int threads) {
  const BeamFan fan(angles, k);
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i)
      cast_fan(m, pose_at(poses, i), fan, [&](std::size_t j, double r) { out[i * k + j] = T(r); });
  });
}

/// Parameters of the fused sensor-model evaluation.
struct SensorModelParams {
  double metres_per_cell;  ///< metres per table cell (ranges are divided by it and rounded)
  Pose2 sensor_offset;     ///< sensor pose in the robot frame
  double squash;           ///< exponent applied to each particle's likelihood
  bool log;                ///< return squash * log-likelihood instead of the likelihood
};

/// Fused beam sensor model (Probabilistic Robotics 6.3): for each pose, casts the K beams from
/// the sensor pose (pose composed with the sensor offset) and accumulates
///   log L = sum_j log table[z_j, d_j],
/// z_j = round(observed[j] / metres_per_cell), d_j = round(range_j / metres_per_cell), both
/// clipped to [0, T - 1]; `table` is row-major T x T indexed [z, d]. Beams whose observed range
/// is not finite are skipped. out[i] = squash * log L (log) or exp(squash * log L); NaN for a
/// non-finite pose. No N x K array is formed: the K log-table rows are gathered once per batch.
template <class M>
void eval_sensor_model(const M& m, const double* poses, std::size_t n, const double* angles,
                       std::size_t k, const double* observed, const double* table, std::size_t t,
                       const SensorModelParams& params, double* out, int threads) {
  std::vector<double> beam_angles;
  std::vector<double> rows;  // rows[j * t + d] = log table[z_j, d], for the beams kept
  for (std::size_t j = 0; j < k; ++j) {
    if (!std::isfinite(observed[j])) continue;
    const double zc = std::round(std::max(0.0, observed[j] / params.metres_per_cell));
    const std::size_t z = std::size_t(std::min(zc, double(t - 1)));
    beam_angles.push_back(angles[j]);
    for (std::size_t d = 0; d < t; ++d) rows.push_back(std::log(table[z * t + d]));
  }
  const BeamFan fan(beam_angles.data(), beam_angles.size());
  const double inv = 1.0 / params.metres_per_cell, top = double(t - 1);
  const Pose2& o = params.sensor_offset;
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const Pose2 p = pose_at(poses, i);
      const double c = std::cos(p.theta), s = std::sin(p.theta);
      const Pose2 sensor{p.x + c * o.x - s * o.y, p.y + s * o.x + c * o.y, p.theta + o.theta};
      double acc = 0.0;
      cast_fan(m, sensor, fan, [&](std::size_t j, double r) {
        // NaN ranges propagate: min/round keep NaN and the comparison below routes it to acc.
        const double d = std::min(std::round(r * inv), top);
        acc += d >= 0.0 ? rows[j * t + std::size_t(d)] : kNaN;
      });
      const double ll = params.squash * acc;
      out[i] = params.log ? ll : std::exp(ll);
    }
  });
}

}  // namespace rangelib
