// Python binding of the likelihood field: argument checking and conversion only.
#include "arrays.hpp"
#include "bindings.hpp"
#include "rangelib/likelihood_field.hpp"

#include <algorithm>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

namespace rangelib::bindings {

namespace {

const char* kClassDoc = R"(Likelihood field sensor model (Probabilistic Robotics 6.4; ROS AMCL's ``likelihood_field``).

Holds, for every cell, the exact Euclidean distance from its centre to the surface of the
occupied cells, the boundary between occupied and free cells: for a free cell to the nearest
point of an occupied cell's square, for an occupied cell to the nearest point of a free cell's
square (the world outside the grid is free). A free cell beside a wall and the wall cell beside
it are both half a cell from the face between them; a cell deep inside a solid block is as far
as it is deep. (ROS AMCL and Beluga measure between cell centres, to the nearest occupied cell:
0 inside every wall cell, 1 cell in the free cell beside it, so a beam that ends on a wall's face
scores best when it ends inside the wall, half a cell too deep, and the best pose is off the
truth wherever walls face one way more than the other.) Stored as uint16, 2 bytes per cell, the
rank of the exact distance among those up to ``max_dist``. ``eval_sensor_model`` weighs
particles against a scan through a second field of 2 bytes per cell made from it for the model's
parameters (kept for the last ones): each cell's log-likelihood quantized to 65536 levels.

Endpoints are treated as AMCL treats them: the cell holding a beam's endpoint is looked up; an
endpoint off the map is at ``max_dist``; an endpoint in an unknown cell gets that cell's
distance to the surface, like any other cell, unless ``unknown`` is given, which puts its
unoccupied cells at ``max_dist`` (so that beams ending in unexplored space are not rewarded for
being near a wall).

Parameters
----------
grid : OccupancyGrid
    The obstacles (what rays stop at).
max_dist : float
    Distance cap, metres (AMCL's ``laser_likelihood_max_dist``, default 2 m). At most 255 cells.
unknown : array_like, shape (H, W), bool, optional
    Unknown cells, to be treated as ``max_dist`` away from any obstacle. Default: none.)";

const char* kDistanceDoc = R"(Distance from each point's cell to the obstacles' surface.

Parameters
----------
points : array_like, shape (M, 2)
    World points ``(x, y)``, metres.

Returns
-------
ndarray, shape (M,), float64
    Metres from the centre of the cell holding each point to the surface (see the class), capped
    at ``max_dist``; ``max_dist`` off the map and (with ``unknown``) in unknown cells; NaN for a
    non-finite point.)";

const char* kSensorDoc = R"(Likelihood-field weight of one scan for each pose, fused: no (N, K) array.

For each pose the laser pose is the pose composed with ``laser_pose``; beam ``j`` ends at the
laser pose moved by ``(r_j cos a_j, r_j sin a_j)`` in its frame, and ``d_j`` is the distance of
that endpoint's cell (see ``distance``). Then

    log L = sum_j log(z_hit * N(d_j; 0, sigma_hit) + z_rand / range_max)

with ``N`` the normalized Gaussian density (1/m, as ``z_rand / range_max``): the product of the
beams' likelihoods, the book's ``likelihood_field_range_finder_model``. AMCL and Beluga instead
add up ``p ** 3`` per beam, a heuristic that is not a likelihood and saturates as beams are
added; the product is, and ``squash`` (< 1, e.g. 1 / K) tempers it for beams that are not
independent.

Each beam's log term is taken to the nearest of 65536 evenly spaced levels from its value at
``max_dist`` to its value at distance 0, so it is off by at most
``(log p(0) - log p(max_dist)) / 131070`` (5e-5 at sigma_hit 0.1 m, z_hit 0.9, z_rand 0.1,
range_max 20 m), and ``squash * log L`` by ``squash`` times that per used beam; ``p`` is floored
at 2.2e-308 (the smallest normal double). The levels are added as integers, so the result is
the same whatever the thread count or vector path. The field of levels is made on the first
call with a new ``sigma_hit``, ``z_hit``, ``z_rand`` or ``range_max`` (about 1 ms on a
1300 x 1300 grid) and kept.

Beams whose range is NaN (dropped), infinite, negative or at least ``range_max`` (AMCL skips
max-range readings) are left out; a pose with no beam left gets log weight 0.

Parameters
----------
poses : array_like, shape (N, 3)
    Robot poses ``(x, y, theta)``, metres and radians, world frame.
angles : array_like, shape (K,)
    Beam angles relative to the laser heading, radians.
ranges : array_like, shape (K,)
    Measured ranges, metres.
sigma_hit : float
    Standard deviation of the hit Gaussian, metres (> 0).
z_hit, z_rand : float
    Mixture weights of the hit Gaussian and of the uniform random reading (>= 0, not both 0).
range_max : float
    Sensor maximum range, metres (> 0).
laser_pose : (float, float, float)
    Laser pose ``(x, y, yaw)`` in the robot frame, metres and radians.
squash : float
    Exponent of each pose's likelihood (> 0).
log : bool
    Return ``squash * log L`` (default) instead of ``L ** squash``.
threads : int
    Worker threads, 0 = all cores. Results do not depend on it.
beam_skip : (float, float, float), optional
    AMCL's beam skipping (its ``likelihood_field_prob`` with ``do_beamskip``):
    ``(beam_skip_distance, beam_skip_threshold, beam_skip_error_threshold)``, e.g.
    ``(0.5, 0.3, 0.9)``. A used beam is explained by a pose when its endpoint's distance (as
    ``distance`` gives it) is below ``beam_skip_distance`` metres (an endpoint at ``max_dist``
    or off the map explains nothing); it is kept when more than ``beam_skip_threshold`` of the
    N poses explain it, and left out of every pose's sum otherwise, unless at least
    ``beam_skip_error_threshold`` of the used beams would be left out: then all are kept (the
    poses are probably in the wrong place). Two passes over the poses, no (N, K) array; the
    weights equal this call's without ``beam_skip`` on the kept beams alone. Default: none.
skipped : ndarray, shape (K,), bool, optional
    Filled with True for each beam left out (False for the others and for unused beams;
    all False without ``beam_skip``).
out : ndarray, shape (N,), float64, optional
    Array to fill (C-contiguous).

Returns
-------
ndarray, shape (N,), float64
    Per-pose (log-)weights; NaN for a non-finite pose, and for every pose if a beam that is
    used has a non-finite angle.)";

}  // namespace

void bind_likelihood_field(py::module_& m) {
  py::class_<LikelihoodField>(m, "LikelihoodField", kClassDoc)
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_dist,
                       const py::object& unknown_obj) {
             if (!g) throw py::type_error("grid must be an OccupancyGrid");
             std::vector<std::uint8_t> unknown;
             if (!unknown_obj.is_none()) {
               py::array a = py::array::ensure(unknown_obj);
               if (!a || (a.dtype().kind() != 'b' && a.dtype().kind() != 'i' &&
                          a.dtype().kind() != 'u'))
                 throw py::type_error("unknown must be a bool array");
               if (a.ndim() != 2 || a.shape(0) != g->height() || a.shape(1) != g->width())
                 throw py::value_error("unknown must have the grid's shape (" +
                                       std::to_string(g->height()) + ", " +
                                       std::to_string(g->width()) + "), got " + shape_of(a));
               unknown = nonzero_bytes(a);
             }
             py::gil_scoped_release release;
             return LikelihoodField(const_grid(g), max_dist, unknown);
           }),
           py::arg("grid"), py::arg("max_dist") = 2.0, py::arg("unknown") = py::none())
      .def_property_readonly("grid", [](const LikelihoodField& self) {
             return std::const_pointer_cast<OccupancyGrid>(self.grid_ptr());
           }, "The OccupancyGrid the field was built for.")
      .def_property_readonly("max_dist", &LikelihoodField::max_dist, "Distance cap, metres.")
      .def_property_readonly("unknown_is_far", &LikelihoodField::unknown_is_far,
                             "Whether an unknown mask puts its cells at max_dist.")
      .def_property_readonly("memory_bytes", &LikelihoodField::memory_bytes,
                             "Bytes of the stored fields: 2 per cell for the distances, 2 more "
                             "once a weight was asked for (the log-likelihood levels).")
      .def("distance",
           [](const LikelihoodField& self, const py::object& points_obj) {
             const DoubleArray pts = points_array(points_obj);
             const std::size_t n = pts.shape(0);
             py::array_t<double> out{py::ssize_t(n)};
             const double* p = pts.data();
             double* o = out.mutable_data();
             py::gil_scoped_release release;
             self.distance(p, n, o);
             return out;
           },
           py::arg("points"), kDistanceDoc)
      .def("eval_sensor_model",
           [](const LikelihoodField& self, const py::object& poses_obj,
              const py::object& angles_obj, const py::object& ranges_obj, double sigma_hit,
              double z_hit, double z_rand, double range_max, const Triple& laser, double squash,
              bool log, int threads, const py::object& out_obj, const py::object& skip_obj,
              const py::object& skipped_obj) {
             const DoubleArray poses = poses_array(poses_obj);
             const DoubleArray angles = vector_array(angles_obj, "angles");
             const DoubleArray ranges = vector_array(ranges_obj, "ranges");
             const std::size_t n = poses.shape(0), k = angles.shape(0);
             if (std::size_t(ranges.shape(0)) != k)
               throw py::value_error("ranges has " + std::to_string(ranges.shape(0)) +
                                     " values but angles has " + std::to_string(k));
             const LikelihoodFieldParams params{sigma_hit, z_hit, z_rand, range_max,
                                                to_pose(laser), squash, log};
             check_params(params);
             const bool skipping = !skip_obj.is_none();
             BeamSkipParams skip;
             if (skipping) {
               const Triple t = skip_obj.cast<Triple>();
               skip = {t[0], t[1], t[2]};
               check_params(skip);
             }
             std::uint8_t* skipped = nullptr;
             if (!skipped_obj.is_none()) {
               if (!py::isinstance<py::array_t<bool>>(skipped_obj))
                 throw py::type_error("skipped must be a bool ndarray");
               auto a = skipped_obj.cast<py::array>();
               if (a.ndim() != 1 || std::size_t(a.shape(0)) != k ||
                   !(a.flags() & py::array::c_style) || !a.writeable())
                 throw py::value_error("skipped must be a writable C-contiguous bool array of "
                                       "shape (" + std::to_string(k) + ",), got " + shape_of(a));
               skipped = static_cast<std::uint8_t*>(a.mutable_data());
             }
             return with_output(weights_output(out_obj, py::ssize_t(n)), {py::ssize_t(n)}, [&](auto* w) {
               if constexpr (std::is_same_v<std::remove_pointer_t<decltype(w)>, double>) {
                 if (skipping) {
                   self.eval_sensor_model(poses.data(), n, angles.data(), ranges.data(), k,
                                          params, skip, w, skipped, threads);
                 } else {
                   if (skipped) std::fill(skipped, skipped + k, std::uint8_t(0));
                   self.eval_sensor_model(poses.data(), n, angles.data(), ranges.data(), k,
                                          params, w, threads);
                 }
               }
             });
           },
           py::arg("poses"), py::arg("angles"), py::arg("ranges"), py::kw_only(),
           py::arg("sigma_hit"), py::arg("z_hit"), py::arg("z_rand"), py::arg("range_max"),
           py::arg("laser_pose") = Triple{0.0, 0.0, 0.0}, py::arg("squash") = 1.0,
           py::arg("log") = true, py::arg("threads") = 0, py::arg("out") = py::none(),
           py::arg("beam_skip") = py::none(), py::arg("skipped") = py::none(), kSensorDoc);
}

}  // namespace rangelib::bindings
