// The batched queries, written once for every method: world -> grid conversion, clipping to the
// grid, the maximum range, non-finite queries, the beam fan, interleaving and the fused sensor
// model.
#pragma once

#include "rangelib/grid.hpp"
#include "rangelib/method.hpp"
#include "rangelib/parallel.hpp"
#include "rangelib/sensor_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <vector>

namespace rangelib {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A query in grid units, ready for a method.
struct GridQuery {
  enum Kind { kCast, kMiss, kInvalid } kind;  ///< cast it; it never meets the grid; not finite
  Ray ray;       ///< start inside the closed grid rectangle (kCast only)
  double t0;     ///< cells from the query's origin to `ray`'s start
  double limit;  ///< cells the method needs to look along `ray`
};

/// The grid ray from (x, y) along the unit direction (dx, dy) at grid heading theta. A ray that
/// starts outside the closed grid rectangle is clipped to it (the world outside the grid is
/// empty), so a method only ever sees rays that start inside the grid; each method stops where
/// its ray leaves the grid.
template <class M>
GridQuery grid_query(const M& m, double x, double y, double dx, double dy, double theta) {
  const double w = m.grid().width(), h = m.grid().height(), max_cells = m.max_cells();
  if (m.grid().contains(x, y))  // starts inside: nothing to clip
    return {GridQuery::kCast, {x, y, dx, dy, theta}, 0.0, max_cells};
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
  if (!clip(x, dx, w) || !clip(y, dy, h) || !(t0 <= t1)) return {GridQuery::kMiss, {}, 0.0, 0.0};
  return {GridQuery::kCast, {x + t0 * dx, y + t0 * dy, dx, dy, theta}, t0, t1 - t0};
}

/// Methods that answer from a ray's start and heading alone, never its direction vector, say
/// `static constexpr bool kUsesDirection = false;` and their rays that start inside the grid
/// skip the sine and cosine (a quarter of a table lookup's time).
template <class M, class = void>
struct uses_direction : std::true_type {};
template <class M>
struct uses_direction<M, std::void_t<decltype(M::kUsesDirection)>>
    : std::bool_constant<M::kUsesDirection> {};

/// The query of a world ray (metres, radians). Always inlined: returned through memory, the
/// query's fields were stored one by one and reloaded as a block, a stall per query (GCC
/// inlined it in some builds and not in the Python module's: GLT 32 -> 38 Mrays/s inlined).
template <class M>
[[gnu::always_inline]] inline GridQuery world_query(const M& m, double x, double y,
                                                    double theta) {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(theta))
    return {GridQuery::kInvalid, {}, 0.0, 0.0};
  const OccupancyGrid& g = m.grid();
  const Eigen::Vector2d p = g.world_to_grid({x, y});
  const double a = g.world_to_grid_angle(theta);
  if constexpr (!uses_direction<M>::value) {
    if (g.contains(p.x(), p.y()))
      return {GridQuery::kCast, {p.x(), p.y(), kNaN, kNaN, a}, 0.0, m.max_cells()};
  }
  return grid_query(m, p.x(), p.y(), std::cos(a), std::sin(a), a);
}

/// Methods written as a resumable walk declare `State`, `State begin(const Ray&, double limit)`
/// and `bool step(State&, double& hit)` (true when done, with `hit` as `cast` would return it).
template <class M, class = void>
struct has_steps : std::false_type {};
template <class M>
struct has_steps<M, std::void_t<typename M::State>> : std::true_type {};

/// Stepped methods whose every query finishes in its first step (one lookup) say
/// `static constexpr bool kOneStep = true;` and declare `void prefetch(const State&) const`,
/// which asks for the memory that step reads: a batch then begins a whole block of queries,
/// prefetches their lookups while it begins the next block, and only then steps them, so many
/// cache and TLB misses overlap the arithmetic instead of kLanes at a time.
template <class M, class = void>
struct one_step : std::false_type {};
template <class M>
struct one_step<M, std::void_t<decltype(M::kOneStep)>> : std::bool_constant<M::kOneStep> {};

/// Methods that march many rays at once in vector lanes say `static constexpr bool kMarches =
/// true;` and declare
///   template <class Next, class Finish> void march(Next&& next, Finish&& finish) const;
/// which casts the rays that next(Ray& ray, double& limit, double& t0, std::size_t& index) gives
/// until it returns false, taking each as a lane frees up, and calls finish(index, t0, hit).
template <class M, class = void>
struct marches : std::false_type {};
template <class M>
struct marches<M, std::void_t<decltype(M::kMarches)>> : std::bool_constant<M::kMarches> {};

/// Methods whose beams from one start point share work declare `Fan`,
///   Fan fan(double x, double y) const;  // a start point in the closed grid rectangle
///   template <class Hit>
///   void cast_fan(const Fan& f, double a, const double* angle, std::size_t k, Hit&& hit) const;
/// which calls hit(j, cast({x, y, ., ., a + angle[j]}, max_cells())) for j = 0, 1, ..., k - 1
/// (any value when a + angle[j] is not finite: the batch answers NaN). The batch prepares each
/// pose's Fan while the previous pose's beams are cast, so `fan` may prefetch what they read.
template <class M, class = void>
struct has_fan : std::false_type {};
template <class M>
struct has_fan<M, std::void_t<typename M::Fan>> : std::true_type {};

/// Range in metres of a hit `hit` cells beyond `t0`, capped at the maximum range (held by value,
/// so that a loop storing ranges keeps them in registers).
struct Metres {
  double max_cells, resolution;
  double operator()(double t0, double hit) const {
    return std::min(max_cells, t0 + hit) * resolution;
  }
};
template <class M>
Metres metres_of(const M& m) {
  return {m.max_cells(), m.grid().resolution()};
}

/// Rays walked side by side by a stepped method; four measured best on ray marching (before it
/// marched in vector lanes; CDDT walks its random queries so, and ray marching without AVX2).
constexpr int kLanes = 4;
/// Queries prepared at a time by a stepped method.
constexpr std::size_t kBlock = 64;

/// Casts the queries query_at(0), ..., query_at(n - 1) (asked for in that order) and calls
/// sink(i, range_metres) for each, NaN for an invalid query. With `Lanes` (a method with
/// steps), walks wait on memory loads, so independent walks go side by side and the processor
/// overlaps those waits: a method that marches in vector lanes takes the queries as its lanes
/// free up; a one-step method begins a block of queries, then steps them; others walk kLanes
/// rays interleaved. Each result is the same as a lone cast's.
template <bool Lanes, class M, class QueryAt, class Sink>
void cast_stream(const M& m, std::size_t n, QueryAt&& query_at, Sink&& sink) {
  const Metres metres = metres_of(m);
  // Reports a query that needs no walking; true if it did.
  const auto settle = [&](std::size_t i, const GridQuery& q) {
    if (q.kind == GridQuery::kCast) return false;
    sink(i, q.kind == GridQuery::kMiss ? metres.max_cells * metres.resolution : kNaN);
    return true;
  };
  const auto finish = [&](std::size_t i, double t0, double hit) { sink(i, metres(t0, hit)); };
  if constexpr (!Lanes) {
    for (std::size_t i = 0; i < n; ++i) {
      const GridQuery q = query_at(i);
      if (!settle(i, q)) finish(i, q.t0, m.cast(q.ray, q.limit));
    }
  } else if constexpr (marches<M>::value) {
    std::size_t i = 0;
    m.march(
        [&](Ray& ray, double& limit, double& t0, std::size_t& index) {
          for (; i < n; ++i) {
            const GridQuery q = query_at(i);
            if (settle(i, q)) continue;
            ray = q.ray;
            limit = q.limit;
            t0 = q.t0;
            index = i++;
            return true;
          }
          return false;
        },
        finish);
  } else if constexpr (one_step<M>::value) {
    // Two blocks in flight: while one block's queries are prepared, the other's lookups are
    // prefetched, one per query prepared, then read. Prefetches interleaved with the
    // arithmetic measured 15% faster than issued by `begin` or in a loop of their own.
    struct Block {
      typename M::State state[kBlock];
      double t0[kBlock];
      std::size_t index[kBlock];
      std::size_t count = 0;
    } blocks[2];
    const auto read = [&](const Block& blk) {
      for (std::size_t c = 0; c < blk.count; ++c) {
        double hit;
        typename M::State st = blk.state[c];
        m.step(st, hit);
        finish(blk.index[c], blk.t0[c], hit);
      }
    };
    int cur = 0;
    for (std::size_t b = 0; b < n; b += kBlock, cur ^= 1) {
      Block& blk = blocks[cur];
      const Block& prev = blocks[cur ^ 1];
      blk.count = 0;
      for (std::size_t i = b, c = 0; i < std::min(n, b + kBlock); ++i, ++c) {
        if (c < prev.count) m.prefetch(prev.state[c]);
        const GridQuery q = query_at(i);  // a local, not a block entry: it stays in registers
        if (settle(i, q)) continue;
        blk.state[blk.count] = m.begin(q.ray, q.limit);
        blk.t0[blk.count] = q.t0;
        blk.index[blk.count++] = i;
      }
      for (std::size_t c = std::min(n - b, kBlock); c < prev.count; ++c) m.prefetch(prev.state[c]);
      read(prev);
    }
    Block& last = blocks[cur ^ 1];
    for (std::size_t c = 0; c < last.count; ++c) m.prefetch(last.state[c]);
    read(last);
  } else {
    struct Lane {
      typename M::State state;
      double t0;
      std::size_t i;
    };
    // Queries are prepared a block at a time, then walked kLanes at a time.
    GridQuery block[kBlock];
    std::size_t index[kBlock];
    for (std::size_t b = 0; b < n; b += kBlock) {
      std::size_t count = 0;
      for (std::size_t i = b; i < std::min(n, b + kBlock); ++i) {
        const GridQuery q = query_at(i);
        if (settle(i, q)) continue;
        block[count] = q;
        index[count++] = i;
      }
      // A fixed number of lanes, idle ones skipped, so the compiler unrolls the lane loop.
      Lane lanes[kLanes];
      bool busy[kLanes];
      std::size_t next = 0;
      int live = 0;
      const auto start = [&](int l) {
        busy[l] = next < count;
        if (!busy[l]) return;
        lanes[l] = {m.begin(block[next].ray, block[next].limit), block[next].t0, index[next]};
        ++next;
        ++live;
      };
      for (int l = 0; l < kLanes; ++l) start(l);
      while (live > 0) {
        for (int l = 0; l < kLanes; ++l) {
          double hit;
          if (busy[l] && m.step(lanes[l].state, hit)) {
            finish(lanes[l].i, lanes[l].t0, hit);
            --live;
            start(l);
          }
        }
      }
    }
  }
}

/// Range in metres of one world ray; NaN for a non-finite query.
template <class M>
double cast_world(const M& m, double x, double y, double theta) {
  double range = kNaN;
  cast_stream<false>(m, 1, [&](std::size_t) { return world_query(m, x, y, theta); },
              [&](std::size_t, double r) { range = r; });
  return range;
}

/// Beam angles relative to the sensor heading, with their cosines and sines computed once per
/// batch so that a fan of K beams costs one sincos per pose, not K.
struct BeamFan {
  explicit BeamFan(const double* angles, std::size_t k) : angle(angles, angles + k), c(k), s(k) {
    for (std::size_t i = 0; i < k; ++i) {
      c[i] = std::cos(angle[i]);
      s[i] = std::sin(angle[i]);
      finite = finite && std::isfinite(angle[i]);
      lowest = std::min(lowest, angle[i]);
      highest = std::max(highest, angle[i]);
    }
  }
  std::size_t size() const { return angle.size(); }
  /// Whether heading a + angle[j] is finite for every beam j. Rounding is monotonic, so when
  /// every angle is finite it suffices that the extreme sums are.
  bool finite_from(double a) const {
    return finite && std::isfinite(a + lowest) && std::isfinite(a + highest);
  }
  std::vector<double> angle, c, s;
  bool finite = true;
  double lowest = 0.0, highest = 0.0;
};

/// A pose in the grid frame (start point in cells, heading), or not valid if not finite.
struct GridPose {
  bool valid;
  double x, y, a;
};

inline GridPose grid_pose(const OccupancyGrid& g, const Pose2& q) {
  if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.theta))
    return {false, 0.0, 0.0, 0.0};
  const Eigen::Vector2d p = g.world_to_grid({q.x, q.y});
  return {true, p.x(), p.y(), g.world_to_grid_angle(q.theta)};
}

/// The beams of one pose's fan as queries: beam_(j) is the ray at heading pose + angle[j].
template <class M>
class PoseBeams {
 public:
  PoseBeams(const M& m, const BeamFan& fan, const GridPose& pose)
      : m_(&m), fan_(&fan), pose_(pose),
        ca_(pose.valid ? std::cos(pose.a) : 0.0), sa_(pose.valid ? std::sin(pose.a) : 0.0) {}

  GridQuery operator()(std::size_t j) const {
    const BeamFan& f = *fan_;
    if (!pose_.valid || !std::isfinite(f.angle[j])) return {GridQuery::kInvalid, {}, 0.0, 0.0};
    const double dx = ca_ * f.c[j] - sa_ * f.s[j], dy = sa_ * f.c[j] + ca_ * f.s[j];
    return grid_query(*m_, pose_.x, pose_.y, dx, dy, pose_.a + f.angle[j]);
  }

 private:
  const M* m_;  // pointers, so that FanQueries can move on to the next pose by assignment
  const BeamFan* fan_;
  GridPose pose_;
  double ca_, sa_;
};

/// The queries of the fans of beams from poses[0], poses[1], ...: query k is beam k % K of pose
/// k / K. They must be asked for in order, k = 0, 1, 2, ...: each pose is converted to the grid
/// once, and no query pays for a division.
template <class M>
class FanQueries {
 public:
  FanQueries(const M& m, const BeamFan& fan, const Pose2* poses)
      : m_(m), fan_(fan), poses_(poses), beams_(m, fan, {false, 0.0, 0.0, 0.0}),
        beam_(fan.size()) {}

  GridQuery operator()(std::size_t /*k*/) {
    if (beam_ == fan_.size()) {
      beam_ = 0;
      beams_ = PoseBeams<M>(m_, fan_, grid_pose(m_.grid(), poses_[++pose_]));
    }
    return beams_(beam_++);
  }

 private:
  const M& m_;
  const BeamFan& fan_;
  const Pose2* poses_;
  PoseBeams<M> beams_;
  std::size_t beam_;                    // next beam of the current pose
  std::size_t pose_ = std::size_t(-1);  // the current pose (none yet)
};

/// Casts the fans of beams from poses[0 .. n) and calls sink(i * K + j, range_metres) for beam j
/// of pose i (in no fixed order: lanes finish out of turn). A method with a fan path (has_fan)
/// casts each pose's beams from inside the grid together: the pose is converted, located and
/// tested once, and each beam costs only its heading bin and lookup; poses outside the grid take
/// the general queries.
template <class M, class Sink>
void cast_fans(const M& m, const BeamFan& fan, const Pose2* poses, std::size_t n, Sink&& sink) {
  const std::size_t k = fan.size();
  if constexpr (!has_fan<M>::value) {
    cast_stream<has_steps<M>::value>(m, n * k, FanQueries<M>(m, fan, poses), sink);
  } else {
    struct Start {
      GridPose pose;
      bool inside;  // valid, and its start point is in the grid: the fan path
      typename M::Fan fan;
    };
    const auto start = [&](const Pose2& q) {
      Start s{grid_pose(m.grid(), q), false, {}};
      s.inside = s.pose.valid && m.grid().contains(s.pose.x, s.pose.y);
      if (s.inside) s.fan = m.fan(s.pose.x, s.pose.y);
      return s;
    };
    if (n == 0) return;
    const Metres metres = metres_of(m);
    Start next = start(poses[0]);
    for (std::size_t i = 0; i < n; ++i) {
      const Start cur = next;
      if (i + 1 < n) next = start(poses[i + 1]);  // its fan's loads overlap this pose's beams
      const auto pose_sink = [&](std::size_t j, double r) { sink(i * k + j, r); };
      if (!cur.inside) {
        cast_stream<false>(m, k, PoseBeams<M>(m, fan, cur.pose), pose_sink);
        continue;
      }
      const double a = cur.pose.a;
      const double* angle = fan.angle.data();
      if (fan.finite_from(a)) {  // the common case, without a test per beam
        m.cast_fan(cur.fan, a, angle, k,
                   [&, metres](std::size_t j, double hit) { pose_sink(j, metres(0.0, hit)); });
      } else {
        m.cast_fan(cur.fan, a, angle, k, [&, metres](std::size_t j, double hit) {
          pose_sink(j, std::isfinite(a + angle[j]) ? metres(0.0, hit) : kNaN);
        });
      }
    }
  }
}

inline Pose2 pose_at(const double* poses, std::size_t i) {
  return {poses[3 * i], poses[3 * i + 1], poses[3 * i + 2]};
}

/// out[i] = range of the ray poses[i] = (x, y, theta), for i < n.
template <class M, class T>
void calc_range_many(const M& m, const double* poses, std::size_t n, T* out, int threads) {
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    cast_stream<has_steps<M>::value>(
        m, e - b,
        [&](std::size_t k) {
          const Pose2 p = pose_at(poses, b + k);
          return world_query(m, p.x, p.y, p.theta);
        },
        [&](std::size_t k, double r) { out[b + k] = T(r); });
  });
}

/// out[i * k + j] = range from poses[i] at heading poses[i].theta + angles[j].
template <class M, class T>
void calc_range_repeat_angles(const M& m, const double* poses, std::size_t n, const double* angles,
                              std::size_t k, T* out, int threads) {
  if (k == 0) return;
  const BeamFan fan(angles, k);
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    std::vector<Pose2> chunk(e - b);
    for (std::size_t i = b; i < e; ++i) chunk[i - b] = pose_at(poses, i);
    cast_fans(m, fan, chunk.data(), e - b,
              [o = out + b * k](std::size_t q, double r) { o[q] = T(r); });
  });
}

/// std::round(x) for x >= 0 or NaN, inline and branch-free (the library call was a tenth of the
/// sensor model, and a branch on the fraction is mispredicted half the time).
inline double round_nonnegative(double x) {
  const double t = std::trunc(x);
  const double up = x - t >= 0.5 ? 1.0 : 0.0;  // x - t is exact
  return t + up;
}

/// Parameters of the fused sensor-model evaluation.
struct SensorModelParams {
  double metres_per_cell;  ///< metres per table cell (ranges are divided by it and rounded)
  Pose2 sensor_offset;     ///< sensor pose in the robot frame
  double squash;           ///< exponent applied to each particle's likelihood
  bool log;                ///< return squash * log-likelihood instead of the likelihood
};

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
/// depend on the thread count.
template <class M>
void eval_sensor_model(const M& m, const double* poses, std::size_t n, const ScanRows& scan,
                       std::size_t t, const SensorModelParams& params, double* out, int threads) {
  const BeamFan fan(scan.angles.data(), scan.angles.size());
  const std::size_t beams = fan.size();
  const double inv = 1.0 / params.metres_per_cell, top = double(t - 1);
  const Pose2& o = params.sensor_offset;
  constexpr std::size_t kPoses = 64;  // poses per block: a small ranges buffer, still many lanes
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    std::vector<Pose2> sensors(kPoses);
    std::vector<double> ranges(kPoses * beams), acc(kPoses);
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
      // Beam by beam across the block: the poses' sums are independent chains of additions
      // (each still in beam order), which the processor overlaps.
      for (std::size_t j = 0; j < beams; ++j) {
        const double* row = scan.rows[j];
        for (std::size_t i = 0; i < count; ++i) {
          // A NaN range stays NaN through min and round and fails the comparison.
          const double d = std::min(round_nonnegative(ranges[i * beams + j] * inv), top);
          acc[i] += d >= 0.0 ? row[std::ptrdiff_t(d)] : kNaN;
        }
      }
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
  eval_sensor_model(m, poses, n, scan_rows(angles, observed, k, params.metres_per_cell, table),
                    table.size(), params, out, threads);
}

/// eval_sensor_model with a plain row-major t x t table of likelihoods.
template <class M>
void eval_sensor_model(const M& m, const double* poses, std::size_t n, const double* angles,
                       std::size_t k, const double* observed, const double* table, std::size_t t,
                       const SensorModelParams& params, double* out, int threads) {
  eval_sensor_model(m, poses, n, scan_rows(angles, observed, k, params.metres_per_cell, table, t),
                    t, params, out, threads);
}

}  // namespace rangelib
