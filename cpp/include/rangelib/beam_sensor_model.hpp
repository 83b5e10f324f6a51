// The fused beam sensor model: the weights of particles from a scan, cast and scored pose by
// pose without an N x K array of ranges.
#pragma once

#include "rangelib/batch.hpp"
#include "rangelib/beam_score.hpp"
#include "rangelib/sensor_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <vector>

namespace rangelib {

/// Parameters of the fused sensor-model evaluation.
struct SensorModelParams {
  /// Metres per table cell (ranges are divided by it and rounded); the grid's resolution if
  /// not given.
  std::optional<double> metres_per_cell;
  Pose2 sensor_offset;  ///< sensor pose in the robot frame
  double squash = 1.0;  ///< exponent applied to each particle's likelihood
  bool log = false;     ///< return squash * log-likelihood instead of the likelihood
};

/// `params` with metres_per_cell set (to the grid's resolution when not given); throws
/// std::invalid_argument unless metres_per_cell and squash are positive and finite and the
/// sensor offset is finite.
inline SensorModelParams checked(SensorModelParams params, const OccupancyGrid& grid) {
  const double mpc = params.metres_per_cell.value_or(grid.resolution());
  if (!(mpc > 0.0) || !std::isfinite(mpc))
    throw std::invalid_argument("metres_per_cell must be positive and finite");
  if (!(params.squash > 0.0) || !std::isfinite(params.squash))
    throw std::invalid_argument("squash must be positive and finite");
  const Pose2& o = params.sensor_offset;
  if (!std::isfinite(o.x) || !std::isfinite(o.y) || !std::isfinite(o.theta))
    throw std::invalid_argument("sensor_offset must be finite");
  params.metres_per_cell = mpc;
  return params;
}

/// The beams of a scan that the sensor model weighs (those with a finite observed range): their
/// angles, and for each the log-table row of its observed range.
struct ScanRows {
  std::vector<double> angles;
  std::vector<const double*> rows;  ///< rows[j][d] = log table[z_j, d]
  std::vector<double> logs;         ///< the rows, when taken from a plain table for this scan
};

/// The table cell of an observed range in metres, clipped to [0, t - 1].
inline std::size_t observed_cell(double observed, double metres_per_cell, std::size_t t) {
  const double z = std::round(std::max(0.0, observed / metres_per_cell));
  return std::size_t(std::min(z, double(t - 1)));
}

/// The rows of a scan from a prepared table.
inline ScanRows scan_rows(const double* angles, const double* observed, std::size_t k,
                          double metres_per_cell, const SensorTable& table) {
  ScanRows scan;
  for (std::size_t j = 0; j < k; ++j) {
    if (!std::isfinite(observed[j])) continue;
    scan.angles.push_back(angles[j]);
    scan.rows.push_back(table.log_row(observed_cell(observed[j], metres_per_cell, table.size())));
  }
  return scan;
}

/// The rows of a scan from a plain row-major t x t table (checked by check_sensor_table): the
/// logs of each row used, once (beams beyond the table's range share its last row).
inline ScanRows scan_rows(const double* angles, const double* observed, std::size_t k,
                          double metres_per_cell, const double* table, std::size_t t) {
  check_sensor_table(table, t);
  ScanRows scan;
  std::vector<std::size_t> offset, offset_of(t, std::size_t(-1));
  for (std::size_t j = 0; j < k; ++j) {
    if (!std::isfinite(observed[j])) continue;
    const std::size_t z = observed_cell(observed[j], metres_per_cell, t);
    if (offset_of[z] == std::size_t(-1)) {
      offset_of[z] = scan.logs.size();
      for (std::size_t d = 0; d < t; ++d) scan.logs.push_back(std::log(table[z * t + d]));
    }
    scan.angles.push_back(angles[j]);
    offset.push_back(offset_of[z]);
  }
  for (std::size_t o : offset) scan.rows.push_back(scan.logs.data() + o);
  return scan;
}

/// Fused beam sensor model (Probabilistic Robotics 6.3): for each pose, casts the scan's beams
/// from the sensor pose (pose composed with the sensor offset) and accumulates
///   log L = sum_j log table[z_j, d_j],
/// z_j = round(observed[j] / metres_per_cell), d_j = round(range_j / metres_per_cell), both
/// clipped to [0, T - 1] (`scan` holds the rows of the z_j, see scan_rows). out[i] =
/// squash * log L (log) or exp(squash * log L); NaN for a non-finite pose. No N x K array is
/// formed: poses go through in blocks. Each pose's sum runs in beam order, so results do not
/// depend on the thread count. `params` as `checked` returns them.
template <class M>
void eval_sensor_model(const M& m, const double* poses, std::size_t n, const ScanRows& scan,
                       std::size_t t, const SensorModelParams& params, double* out, int threads) {
  [[maybe_unused]] const auto guard = reading(m);
  const BeamFan fan(scan.angles.data(), scan.angles.size());
  const std::size_t beams = fan.size();
  const double inv = 1.0 / *params.metres_per_cell, top = double(t - 1);
  const Pose2& o = params.sensor_offset;
  constexpr std::size_t kPoses = 64;  // poses per block: a small ranges buffer, still many lanes
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    std::vector<Pose2> sensors(kPoses);
    std::vector<double> ranges(kPoses * beams), acc(kPoses);
    std::vector<std::int32_t> cells(kPoses * beams);
    for (std::size_t b0 = b; b0 < e; b0 += kPoses) {
      const std::size_t count = std::min(kPoses, e - b0);
      for (std::size_t i = 0; i < count; ++i) {
        const Pose2 p = pose_at(poses, b0 + i);
        if (o.x == 0.0 && o.y == 0.0) {  // no sine and cosine (a NaN heading stays invalid)
          sensors[i] = {p.x, p.y, p.theta + o.theta};
        } else {
          const double c = std::cos(p.theta), s = std::sin(p.theta);
          sensors[i] = {p.x + c * o.x - s * o.y, p.y + s * o.x + c * o.y, p.theta + o.theta};
        }
        const Pose2& q = sensors[i];
        acc[i] = std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.theta) ? 0.0 : kNaN;
      }
      cast_fans(m, fan, sensors.data(), count, [&](std::size_t q, double r) { ranges[q] = r; });
      table_cells(ranges.data(), count * beams, inv, top, cells.data());
      add_log_likelihoods(scan.rows.data(), cells.data(), count, beams, acc.data());
      for (std::size_t i = 0; i < count; ++i) {
        const double ll = params.squash * acc[i];
        out[b0 + i] = params.log ? ll : std::exp(ll);
      }
    }
  });
}

/// eval_sensor_model of the scan (angles, observed: k beams, observed ranges in metres, beams
/// with a non-finite range skipped) with a prepared table.
template <class M>
void eval_sensor_model(const M& m, const double* poses, std::size_t n, const double* angles,
                       std::size_t k, const double* observed, const SensorTable& table,
                       const SensorModelParams& params, double* out, int threads) {
  const SensorModelParams p = checked(params, m.grid());
  eval_sensor_model(m, poses, n, scan_rows(angles, observed, k, *p.metres_per_cell, table),
                    table.size(), p, out, threads);
}

/// eval_sensor_model with a plain row-major t x t table of likelihoods.
template <class M>
void eval_sensor_model(const M& m, const double* poses, std::size_t n, const double* angles,
                       std::size_t k, const double* observed, const double* table, std::size_t t,
                       const SensorModelParams& params, double* out, int threads) {
  const SensorModelParams p = checked(params, m.grid());
  eval_sensor_model(m, poses, n, scan_rows(angles, observed, k, *p.metres_per_cell, table, t),
                    t, p, out, threads);
}

}  // namespace rangelib
