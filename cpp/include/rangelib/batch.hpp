// The batched queries, written once for every method: world -> grid conversion, clipping to the
// grid, the maximum range, non-finite queries, the beam fan and interleaving.
#pragma once

#include "rangelib/geometry.hpp"
#include "rangelib/grid.hpp"
#include "rangelib/method.hpp"
#include "rangelib/parallel.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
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
  const Span span = clip_to_box(x, y, dx, dy, {0.0, w, 0.0, h}, {0.0, max_cells});
  if (span.empty()) return {GridQuery::kMiss, {}, 0.0, 0.0};
  const double t0 = span.t0;
  return {GridQuery::kCast, {x + t0 * dx, y + t0 * dy, dx, dy, theta}, t0, span.t1 - t0};
}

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
  if (!std::isfinite(a)) return {GridQuery::kInvalid, {}, 0.0, 0.0};
  // A finite point whose cells overflow is farther from the grid than any maximum range.
  if (!std::isfinite(p.x()) || !std::isfinite(p.y())) return {GridQuery::kMiss, {}, 0.0, 0.0};
  if constexpr (!uses_direction<M>::value) {
    if (g.contains(p.x(), p.y()))
      return {GridQuery::kCast, {p.x(), p.y(), kNaN, kNaN, a}, 0.0, m.max_cells()};
  }
  return grid_query(m, p.x(), p.y(), std::cos(a), std::sin(a), a);
}

/// Range in metres of a hit `hit` cells beyond `t0`, capped at the maximum range (held by value,
/// so that a loop storing ranges keeps them in registers). Capped in metres too: max_range /
/// resolution * resolution may round above max_range.
struct Metres {
  double max_cells, resolution, max_range;
  double operator()(double t0, double hit) const {
    return std::min(max_range, std::min(max_cells, t0 + hit) * resolution);
  }
};
template <class M>
Metres metres_of(const M& m) {
  return {m.max_cells(), m.grid().resolution(), m.max_range()};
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
    sink(i, q.kind == GridQuery::kMiss ? metres.max_range : kNaN);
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
  [[maybe_unused]] const auto guard = reading(m);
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

/// A pose in the grid frame (start point in cells, heading), or not valid if not finite; `far`
/// when its start point overflows the grid's units (as world_query: every beam misses).
struct GridPose {
  bool valid;
  double x, y, a;
  bool far = false;
};

inline GridPose grid_pose(const OccupancyGrid& g, const Pose2& q) {
  if (!std::isfinite(q.x) || !std::isfinite(q.y) || !std::isfinite(q.theta))
    return {false, 0.0, 0.0, 0.0};
  const Eigen::Vector2d p = g.world_to_grid({q.x, q.y});
  const double a = g.world_to_grid_angle(q.theta);
  if (!std::isfinite(a)) return {false, 0.0, 0.0, 0.0};
  if (!std::isfinite(p.x()) || !std::isfinite(p.y())) return {true, 0.0, 0.0, a, true};
  return {true, p.x(), p.y(), a};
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
    const double heading = pose_.a + f.angle[j];  // overflows only for headings near 1e308
    if (!pose_.valid || !std::isfinite(heading)) return {GridQuery::kInvalid, {}, 0.0, 0.0};
    if (pose_.far) return {GridQuery::kMiss, {}, 0.0, 0.0};
    const double dx = ca_ * f.c[j] - sa_ * f.s[j], dy = sa_ * f.c[j] + ca_ * f.s[j];
    return grid_query(*m_, pose_.x, pose_.y, dx, dy, heading);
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
      s.inside = s.pose.valid && !s.pose.far && m.grid().contains(s.pose.x, s.pose.y);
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
  [[maybe_unused]] const auto guard = reading(m);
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
  check_threads(threads);  // checked even when there is nothing to cast, as parallel_for does
  if (k == 0) return;
  [[maybe_unused]] const auto guard = reading(m);
  const BeamFan fan(angles, k);
  parallel_for(n, threads, [&](std::size_t b, std::size_t e) {
    std::vector<Pose2> chunk(e - b);
    for (std::size_t i = b; i < e; ++i) chunk[i - b] = pose_at(poses, i);
    cast_fans(m, fan, chunk.data(), e - b,
              [o = out + b * k](std::size_t q, double r) { o[q] = T(r); });
  });
}

}  // namespace rangelib
