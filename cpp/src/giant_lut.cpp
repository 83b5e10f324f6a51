#include "rangelib/giant_lut.hpp"

#include "rangelib/byte_size.hpp"
#include "rangelib/corner.hpp"
#include "rangelib/geometry.hpp"
#include "rangelib/parallel.hpp"
#include "rangelib/structure_file.hpp"

#include <limits>
#include <stdexcept>
#include <string>

namespace rangelib {
namespace {

constexpr char kKind[] = "GIANTLUT";
constexpr int kChunk = 16;  // headings swept together before they are interleaved into the table
constexpr double kInf = std::numeric_limits<double>::infinity();

}  // namespace

GiantLUT::GiantLUT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
                   std::size_t max_bytes)
    : GiantLUT(std::move(grid), max_range, theta_bins, max_bytes, true) {}

GiantLUT::GiantLUT(std::shared_ptr<const OccupancyGrid> grid, double max_range, int theta_bins,
                   std::size_t max_bytes, bool build_now)
    : Method(std::move(grid), max_range), bins_(theta_bins) {
  set_up(max_bytes);
  if (build_now) build();
}

std::size_t GiantLUT::build_bytes(const OccupancyGrid& grid, int theta_bins) {
  const int bins = AngleBins(theta_bins).count();  // throws for a count it refuses
  const double cells = double(grid.height()) * grid.width();
  const double bytes = cells * (double(bins) + std::min(bins, kChunk)) * sizeof(std::uint16_t);
  // Saturated: a count past size_t is over any budget, not a small wrapped-around one.
  return bytes < 1.8e19 ? std::size_t(bytes) : std::numeric_limits<std::size_t>::max();
}

void GiantLUT::set_up(std::size_t max_bytes) {
  const OccupancyGrid& g = grid();
  const std::size_t need = build_bytes(g, bins_.count());
  if (need > max_bytes)
    throw std::invalid_argument(
        "GiantLUT for a " + std::to_string(g.height()) + " x " + std::to_string(g.width()) +
        " grid at theta_bins = " + std::to_string(bins_.count()) + " needs " + byte_size(need) +
        " (2 bytes per cell and bin, plus the build's scratch), more than max_bytes = " +
        byte_size(max_bytes) + "; use fewer theta_bins, a larger max_bytes, or CDDT");
  heading_.resize(bins_.count());
  for (int k = 0; k < bins_.count(); ++k)
    heading_[k] = {std::cos(bins_.angle(k)), std::sin(bins_.angle(k))};
  // No range inside the grid exceeds its diagonal; leave a cell for the off-centre correction.
  cap_cells_ = std::min(max_cells(), std::hypot(g.width(), g.height())) + 1.0;
  scale_ = (kBeyond - 1) / cap_cells_;
  inv_scale_ = 1.0 / scale_;
}

void GiantLUT::sweep(int k, std::uint16_t* plane) const {
  const OccupancyGrid& g = grid();
  const int w = g.width(), h = g.height();
  const double cs = heading_[k].cos, sn = heading_[k].sin;
  // Lateral coordinate l = y cos - x sin; line j runs at l = l_lo + j + 0.5, and a cell belongs
  // to the line nearest its centre, which therefore crosses the cell.
  const DirectionExtent extent = direction_extent(w, h, cs, sn);
  const double l_lo = extent.l_lo;
  const int lines = int(std::floor(extent.l_hi - l_lo)) + 1;
  const auto line_of = [&](int r, int c) {
    return std::clamp(int(std::floor((r + 0.5) * cs - (c + 0.5) * sn - l_lo)), 0, lines - 1);
  };
  const double dtc = cs != 0 ? std::abs(1.0 / cs) : kInf, dtr = sn != 0 ? std::abs(1.0 / sn) : kInf;
  const int step_c = cs > 0 ? -1 : 1, step_r = sn > 0 ? -1 : 1;  // walking backwards
  for (int j = 0; j < lines; ++j) {
    const double l = l_lo + j + 0.5, px = -l * sn, py = l * cs;  // point of the line at t = 0
    // The line's t-range inside the grid rectangle.
    const Span in_grid =
        clip_to_box(px, py, cs, sn, {0.0, double(w), 0.0, double(h)}, {-kInf, kInf});
    const double t_lo = in_grid.t0, t_hi = in_grid.t1;
    if (!(t_lo < t_hi)) continue;
    // Amanatides-Woo walk from the far end back to t_lo; u is the distance walked.
    const double qx = px + t_hi * cs, qy = py + t_hi * sn, length = t_hi - t_lo;
    auto [r, c] = g.cell_of(qx, qy);
    double uc = cs != 0 ? (cs > 0 ? qx - c : c + 1 - qx) * dtc : kInf;
    double ur = sn != 0 ? (sn > 0 ? qy - r : r + 1 - qy) * dtr : kInf;
    double next = kInf;  // t at which the line enters the nearest obstacle ahead
    for (;;) {
      const double u_out = std::min({uc, ur, length});
      const std::size_t cell = std::size_t(r) * w + c;
      if (g.occupied(r, c)) {
        plane[cell] = 0;
        next = t_hi - u_out;
      } else if (line_of(r, c) == j) {
        const double range = next - ((c + 0.5) * cs + (r + 0.5) * sn);
        plane[cell] = range >= cap_cells_
                          ? kBeyond
                          : std::uint16_t(std::clamp(std::round(range * scale_), 1.0, kBeyond - 1.0));
      }
      if (u_out >= length) break;
      if (through_corner(uc, ur)) {
        // Through a corner (corner.hpp): an occupied cell touched there is the obstacle ahead
        // of the cells behind it; the walk goes on diagonally.
        const auto blocked = [&](int rr, int cc) { return g.inside(rr, cc) && g.occupied(rr, cc); };
        if (blocked(r, c + step_c) || blocked(r + step_r, c)) next = t_hi - u_out;
        c += step_c;
        r += step_r;
        uc += dtc;
        ur += dtr;
      } else if (uc < ur) {
        c += step_c;
        uc += dtc;
      } else {
        r += step_r;
        ur += dtr;
      }
      if (!g.inside(r, c)) break;
    }
  }
}

void GiantLUT::build() {
  const OccupancyGrid& g = grid();
  const std::size_t cells = std::size_t(g.height()) * g.width(), bins = bins_.count();
  table_.assign(cells * bins, 0);
  std::vector<std::uint16_t> planes(cells * std::min<std::size_t>(bins, kChunk));
  for (std::size_t k0 = 0; k0 < bins; k0 += kChunk) {
    const std::size_t chunk = std::min<std::size_t>(kChunk, bins - k0);
    parallel_for(chunk, 0, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) sweep(int(k0 + i), planes.data() + i * cells);
    });
    parallel_for(cells, 0, [&](std::size_t b, std::size_t e) {
      for (std::size_t cell = b; cell < e; ++cell)
        for (std::size_t i = 0; i < chunk; ++i)
          table_[cell * bins + k0 + i] = planes[i * cells + cell];
    });
  }
}

void GiantLUT::save(const std::string& path) const {
  StructureWriter out(path, kKind, grid(), {max_range(), theta_bins(), 0});
  out.write(table_);
  out.close();
}

GiantLUT GiantLUT::load(const std::string& path, std::shared_ptr<const OccupancyGrid> grid,
                        std::size_t max_bytes) {
  StructureReader in(path, kKind, checked_grid(grid));
  return in.named([&] {
    const StructureParams p = in.params();
    if (p.flags != 0) throw std::invalid_argument("unknown flags in its header");
    GiantLUT lut(std::move(grid), p.max_range, p.theta_bins, max_bytes, false);  // the budget
    // Read straight into the table's huge pages: through a plain vector and a copy it took
    // twice the memory and a page fault per 4 KiB (half of `localizer run`'s on robotdata1).
    lut.table_ = in.read<std::uint16_t, Table::allocator_type>();
    if (lut.table_.size() != std::size_t(lut.grid().height()) * lut.grid().width() * p.theta_bins)
      throw std::invalid_argument("its table does not fit the grid");
    return lut;
  });
}

}  // namespace rangelib
