#include "rangelib/cddt.hpp"

#include "rangelib/byte_size.hpp"
#include "rangelib/corner.hpp"
#include "rangelib/geometry.hpp"
#include "rangelib/parallel.hpp"
#include "rangelib/structure_file.hpp"

#include <limits>
#include <stdexcept>

namespace rangelib {
namespace {

constexpr char kKind[] = "CDDT";
constexpr std::uint32_t kPrunedFlag = 1;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTouch = 1e-4;  // chords this close come from cells sharing a boundary
constexpr double kSMargin = 1.0;  // cells of coordinate range kept beyond the grid's corners

/// Directions stored for `bins` heading bins: theta and theta + pi share one when they pair up.
std::size_t directions_of(int bins) { return bins % 2 == 0 ? bins / 2 : bins; }

/// The fewest lines a direction has: its lateral extent w |sin| + h |cos| is at least min(w, h).
std::size_t min_lines_per_direction(const OccupancyGrid& g) {
  return std::size_t(CDDT::kLinesPerCell) * std::size_t(std::min(g.width(), g.height()));
}

void check_budget(const OccupancyGrid& g, int theta_bins, std::size_t max_bytes) {
  const std::size_t need = CDDT::build_bytes(g, theta_bins);
  if (need > max_bytes)
    throw std::invalid_argument(
        "CDDT for a " + std::to_string(g.height()) + " x " + std::to_string(g.width()) +
        " grid at theta_bins = " + std::to_string(theta_bins) + " needs at least " +
        byte_size(need) + " (its line table), more than max_bytes = " + byte_size(max_bytes) +
        "; use fewer theta_bins or a larger max_bytes");
}

}  // namespace

std::size_t CDDT::build_bytes(const OccupancyGrid& grid, int theta_bins) {
  const AngleBins bins(theta_bins);  // throws for a count it refuses
  // Per line an offset and, while building, a count; per direction its Direction.
  const double bytes =
      double(directions_of(bins.count())) *
      (double(min_lines_per_direction(grid)) * 2 * sizeof(std::uint32_t) + sizeof(Direction));
  return bytes < 1.8e19 ? std::size_t(bytes) : std::numeric_limits<std::size_t>::max();
}

CDDT::CDDT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
           bool prune_now, std::size_t max_bytes)
    : Method(std::move(grid), max_range), bins_(theta_bins), occupied_(this->grid()) {
  check_budget(this->grid(), theta_bins, max_bytes);
  lay_out_directions();
  build();
  if (prune_now) prune();
}

CDDT::CDDT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
           bool pruned, std::vector<std::uint32_t> line_start, std::vector<Coord> coords)
    : Method(std::move(grid), max_range),
      bins_(theta_bins),
      occupied_(this->grid()),
      pruned_(pruned),
      line_start_(line_start.begin(), line_start.end()),
      coords_(coords.begin(), coords.end()) {
  lay_out_directions();
  const std::size_t lines = dirs_.empty() ? 0 : dirs_.back().first_line + dirs_.back().lines;
  bool ok = line_start_.size() == lines + 1 && coords_.size() >= 2 && line_start_.front() == 1 &&
            line_start_.back() == coords_.size() - 1;
  for (std::size_t i = 1; ok && i < line_start_.size(); ++i)
    ok = line_start_[i - 1] <= line_start_[i] && (line_start_[i] - line_start_[i - 1]) % 2 == 0;
  if (!ok) throw std::invalid_argument("its line table does not fit the grid");
}

void CDDT::lay_out_directions() {
  const OccupancyGrid& g = grid();
  // theta and theta + pi share a direction when the bins pair up.
  const int count = int(directions_of(bins_.count()));
  dirs_.clear();
  std::size_t first_line = 0;
  double extent = 1.0;  // of s over the grid, in cells, for the widest direction
  for (int k = 0; k < count; ++k) {
    const double a = bins_.angle(k), c = std::cos(a), s = std::sin(a);
    const DirectionExtent e = direction_extent(g.width(), g.height(), c, s);
    const double s_lo = e.s_lo - kSMargin;
    extent = std::max(extent, e.s_hi + kSMargin - s_lo);
    const int lines = int(std::floor((e.l_hi - e.l_lo) * kLinesPerCell)) + 1;
    dirs_.push_back({c, s, e.l_lo, s_lo, std::uint32_t(first_line), lines});
    first_line += lines;
  }
  scale_ = std::numeric_limits<Coord>::max() / extent;
  inv_scale_ = 1.0 / scale_;
  if (first_line >= std::numeric_limits<std::uint32_t>::max())
    throw std::length_error("CDDT: too many lines for this grid and theta_bins");
}

void CDDT::build() {
  const OccupancyGrid& g = grid();
  // The occupied cells, row by row: row_start[r] .. row_start[r + 1] index occupied_cols.
  // Cells whose 8 neighbours are all occupied are left out, and the gaps they leave in the
  // merged intervals are closed again below: blocking unknown space is nearly all interior
  // (basement_fixed: 99% of 1.4M occupied cells), and the build's time grows with the cells.
  const auto interior = [&](int r, int c) {
    if (r == 0 || c == 0 || r == g.height() - 1 || c == g.width() - 1) return false;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc)
        if (!g.occupied(r + dr, c + dc)) return false;
    return true;
  };
  std::vector<std::uint32_t> row_start(1, 0);
  std::vector<int> occupied_cols;
  for (int r = 0; r < g.height(); ++r) {
    for (int c = 0; c < g.width(); ++c)
      if (g.occupied(r, c) && !interior(r, c)) occupied_cols.push_back(c);
    row_start.push_back(std::uint32_t(occupied_cols.size()));
  }
  const double per_cell = kLinesPerCell;
  // Directions are independent: built in parallel, each into its own arrays, then joined.
  std::vector<std::vector<Coord>> dir_coords(dirs_.size());
  std::vector<std::vector<std::uint32_t>> dir_counts(dirs_.size());  // coordinates per line
  // One task per worker, directions dealt round-robin, so that each worker reuses its line
  // buffers (allocating them per direction cost more than the build itself).
  const std::size_t workers = std::min<std::size_t>(hardware_threads(), dirs_.size());
  const auto build_direction = [&](std::size_t k, std::vector<std::vector<float>>& lines) {
    const Direction& d = dirs_[k];
    lines.resize(d.lines);
    for (auto& line : lines) line.clear();
    // A cell's corners span lateral coordinates base + [lo, hi].
    const DirectionExtent unit = direction_extent(1.0, 1.0, d.cos, d.sin);
    const double lo = unit.l_lo, hi = unit.l_hi;
    const auto add_cell = [&](int r, int c) {
      const double base = r * d.cos - c * d.sin - d.lateral_min;
      // Lines whose centre (j + 0.5) / per_cell lies within the cell's lateral span.
      const int j0 = std::max(0, int(std::ceil((base + lo) * per_cell - 0.5)));
      const int j1 = std::min(d.lines - 1, int(std::floor((base + hi) * per_cell - 0.5)));
      for (int j = j0; j <= j1; ++j) {
        const double l = d.lateral_min + (j + 0.5) / per_cell;
        // The line is l * (-sin, cos) + t * (cos, sin); [t0, t1] is its chord through the cell.
        const Span chord = clip_to_box(-l * d.sin, l * d.cos, d.cos, d.sin,
                                       {double(c), c + 1.0, double(r), r + 1.0}, {-kInf, kInf});
        // A line through a cell's corner touches it (within rounding: corner.hpp).
        if (!(chord.t0 <= chord.t1 + kCorner)) continue;
        const double t0 = chord.t0, t1 = std::max(chord.t0, chord.t1);
        std::vector<float>& line = lines[j];
        if (!line.empty() && t0 <= line.back() + kTouch)
          line.back() = std::max(line.back(), float(t1));  // touching cells: one interval
        else {
          line.push_back(float(t0));
          line.push_back(float(t1));
        }
      }
    };
    // Rows in the direction of sin, columns in the direction of cos: every line then meets
    // its cells in order of increasing distance, so the lines come out sorted.
    for (int i = 0; i < g.height(); ++i) {
      const int r = d.sin >= 0 ? i : g.height() - 1 - i;
      const std::uint32_t b = row_start[r], e = row_start[r + 1];
      if (d.cos >= 0)
        for (std::uint32_t q = b; q < e; ++q) add_cell(r, occupied_cols[q]);
      else
        for (std::uint32_t q = e; q > b; --q) add_cell(r, occupied_cols[q - 1]);
    }
    // A gap between two intervals of a line lies in free cells only or in left-out cells only
    // (a left-out cell's neighbours all add their chords), so its middle tells which; a gap in
    // left-out cells is closed, which gives the intervals of the full build.
    for (int j = 0; j < d.lines; ++j) {
      std::vector<float>& line = lines[j];
      const double l = d.lateral_min + (j + 0.5) / per_cell;
      std::size_t kept = 0;
      for (std::size_t i = 0; i < line.size(); i += 2) {
        if (kept > 0) {
          const double t = 0.5 * (double(line[kept - 1]) + line[i]);
          const int c = int(std::floor(-l * d.sin + t * d.cos));
          const int r = int(std::floor(l * d.cos + t * d.sin));
          if (g.inside(r, c) && g.occupied(r, c)) {
            line[kept - 1] = std::max(line[kept - 1], line[i + 1]);
            continue;
          }
        }
        line[kept++] = line[i];
        line[kept++] = line[i + 1];
      }
      line.resize(kept);
    }
    std::size_t total = 0;
    for (const auto& line : lines) total += line.size();
    dir_coords[k].reserve(total);
    dir_counts[k].reserve(lines.size());
    for (const auto& line : lines) {
      for (float t : line)
        dir_coords[k].push_back(Coord(std::clamp(std::round((t - d.s_lo) * scale_), 0.0, 65535.0)));
      dir_counts[k].push_back(std::uint32_t(line.size()));
    }
  };
  parallel_for(workers, int(workers), [&](std::size_t first, std::size_t last) {
    std::vector<std::vector<float>> lines;
    for (std::size_t worker = first; worker < last; ++worker)
      for (std::size_t k = worker; k < dirs_.size(); k += workers) build_direction(k, lines);
  });
  std::size_t total = 2;  // the sentinels
  for (const auto& c : dir_coords) total += c.size();
  if (total >= std::numeric_limits<std::uint32_t>::max())
    throw std::length_error("CDDT: too many intervals for 32-bit offsets; use fewer theta_bins");
  coords_.clear();
  coords_.reserve(total);
  coords_.push_back(0);  // sentinel
  line_start_.assign(1, 1);
  for (std::size_t k = 0; k < dirs_.size(); ++k) {
    std::size_t at = coords_.size();
    for (std::uint32_t n : dir_counts[k]) line_start_.push_back(std::uint32_t(at += n));
    coords_.insert(coords_.end(), dir_coords[k].begin(), dir_coords[k].end());
    std::vector<Coord>().swap(dir_coords[k]);  // freed as soon as copied
  }
  coords_.push_back(0);  // sentinel
}

void CDDT::prune(const std::vector<std::uint8_t>& free) {
  // Built aside from the arrays in use (only a change writes them, and this holds the only
  // one), then swapped in with no query inside: queries in flight finish on the old ones.
  const auto changing = gate_->changing();
  const OccupancyGrid& g = grid();
  const int h = g.height(), w = g.width();
  if (!free.empty() && free.size() != std::size_t(h) * w)
    throw std::invalid_argument("free must have the grid's shape");
  const auto starts_here = [&](int r, int c) {
    return !g.occupied(r, c) && (free.empty() || free[std::size_t(r) * w + c]);
  };
  const double per_cell = kLinesPerCell;
  std::vector<std::uint32_t> new_start(1, 1);
  decltype(coords_) kept(1, 0);  // sentinel
  std::vector<std::uint8_t> reached;  // [j * slots + k]: a query may start on line j, s-slot k
  std::vector<std::uint32_t> count;   // prefix counts of reached slots along one line
  for (const Direction& d : dirs_) {
    // Distance s along the heading spans [s_lo, s_lo + slots) over the grid, in 1-cell slots.
    const DirectionExtent e = direction_extent(w, h, d.cos, d.sin);
    const double s_lo = e.s_lo - 2.0, s_hi = e.s_hi + 2.0;
    const int slots = int(std::ceil(s_hi - s_lo)) + 1;
    reached.assign(std::size_t(d.lines) * slots, 0);
    // Mark the slot of each start cell's centre, then widen the marks by the most a point of
    // the cell can differ from its centre (half_span in both coordinates, plus rounding).
    const double half_span = 0.5 * (std::abs(d.cos) + std::abs(d.sin)) + 1e-6;
    const int widen_j = int(std::ceil(half_span * per_cell)), widen_k = int(std::ceil(half_span));
    for (int r = 0; r < h; ++r) {
      const double l0 = (r + 0.5) * d.cos - 0.5 * d.sin - d.lateral_min;
      const double s0 = 0.5 * d.cos + (r + 0.5) * d.sin - s_lo;
      for (int c = 0; c < w; ++c)
        if (starts_here(r, c)) {
          const int j = std::clamp(int(std::floor((l0 - c * d.sin) * per_cell)), 0, d.lines - 1);
          reached[std::size_t(j) * slots + int(s0 + c * d.cos)] = 1;
        }
    }
    for (int j = 0; j < d.lines; ++j) {  // widen along s
      std::uint8_t* line = reached.data() + std::size_t(j) * slots;
      for (int pass = 0; pass < widen_k; ++pass) {
        std::uint8_t before = 0;
        for (int k = 0; k < slots; ++k) {
          const std::uint8_t here = line[k];
          line[k] = here | before | (k + 1 < slots ? line[k + 1] : 0);
          before = here;
        }
      }
    }
    for (int pass = 0; pass < widen_j; ++pass) {  // widen across lines
      std::vector<std::uint8_t> prev(reached.begin(), reached.begin() + slots);
      for (int j = 0; j < d.lines; ++j) {
        std::uint8_t* line = reached.data() + std::size_t(j) * slots;
        const std::uint8_t* next = j + 1 < d.lines ? line + slots : nullptr;
        for (int k = 0; k < slots; ++k) {
          const std::uint8_t here = line[k];
          line[k] = here | prev[k] | (next ? next[k] : 0);
          prev[k] = here;
        }
      }
    }
    const auto slot = [&](double s) { return std::clamp(int(std::floor(s - s_lo)), 0, slots - 1); };
    for (int j = 0; j < d.lines; ++j) {
      const std::uint8_t* line_reached = reached.data() + std::size_t(j) * slots;
      count.assign(slots + 1, 0);
      for (int k = 0; k < slots; ++k) count[k + 1] = count[k] + line_reached[k];
      const auto any_start = [&](double a, double b) { return count[slot(b) + 1] > count[slot(a)]; };
      const std::uint32_t line = d.first_line + j;
      const Coord* coords = coords_.data() + line_start_[line];
      const std::size_t n = line_start_[line + 1] - line_start_[line];
      const auto a = [&](std::size_t i) { return coords[i] * inv_scale_ + d.s_lo; };
      for (std::size_t i = 0; i < n; i += 2) {
        // Forward queries with s in (previous exit, exit] answer with interval i, backward
        // queries with s in [entry, next entry) too; keep it if a query can start there.
        const double prev_exit = i > 0 ? a(i - 1) : s_lo, next_entry = i + 2 < n ? a(i + 2) : s_hi;
        if (any_start(prev_exit, a(i + 1)) || any_start(a(i), next_entry)) {
          kept.push_back(coords[i]);
          kept.push_back(coords[i + 1]);
        }
      }
      new_start.push_back(std::uint32_t(kept.size()));
    }
  }
  kept.push_back(0);  // sentinel
  kept.shrink_to_fit();
  decltype(line_start_) starts(new_start.begin(), new_start.end());
  gate_->publish([&] {
    line_start_.swap(starts);
    coords_.swap(kept);
    pruned_ = true;
  });
}

std::size_t CDDT::memory_bytes() const {
  const ChangeGate::Reading guard(*gate_);
  return coords_.size() * sizeof(Coord) + line_start_.size() * sizeof(std::uint32_t) +
         dirs_.size() * sizeof(Direction) + occupied_.memory_bytes();
}

void CDDT::save(const std::string& path) const {
  const ChangeGate::Reading guard(*gate_);
  StructureWriter out(path, kKind, grid(), {max_range(), theta_bins(), pruned_ ? kPrunedFlag : 0});
  out.write(line_start_);
  out.write(coords_);
  out.close();
}

CDDT CDDT::load(const std::string& path, std::shared_ptr<const OccupancyGrid> grid,
                std::size_t max_bytes) {
  const OccupancyGrid& g = checked_grid(grid);
  StructureReader in(path, kKind, g);
  return in.named([&] {
    const StructureParams p = in.params();
    if (p.flags & ~kPrunedFlag) throw std::invalid_argument("unknown flags in its header");
    check_budget(g, p.theta_bins, max_bytes);  // before anything the header sizes
    std::vector<std::uint32_t> line_start = in.read<std::uint32_t>();
    // The file bounds the work a patched header can cause: every direction has its lines.
    if (line_start.size() / directions_of(p.theta_bins) < min_lines_per_direction(g))
      throw std::invalid_argument("its line table is too short for theta_bins = " +
                                  std::to_string(p.theta_bins));
    std::vector<Coord> coords = in.read<Coord>();
    return CDDT(std::move(grid), p.max_range, p.theta_bins, (p.flags & kPrunedFlag) != 0,
                std::move(line_start), std::move(coords));
  });
}

}  // namespace rangelib
