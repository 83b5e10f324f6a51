// Binds CDDT (and its pruned form, PCDDT).
#include "arrays.hpp"
#include "bindings.hpp"
#include "queries.hpp"

#include "rangelib/cddt.hpp"

#include <pybind11/stl/filesystem.h>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace rangelib::bindings {

void bind_cddt(py::module_& m) {
  bind_queries<CDDT>(m, "CDDT", R"(Compressed Directional Distance Transform (CDDT / PCDDT).

For each of ``theta_bins`` headings, the obstacle intervals crossed by lines parallel to it,
two lines per cell of width; a query takes the nearest heading bin and the nearest line and is
one binary search. Error comes only from that discretization (measured in BENCHMARKS.md and
asserted in tests/test_cddt_glt_accuracy.py): at the default 1440 bins about 96% of rays on the
CDDT paper's basement map are within one cell of exact, at 108 bins about 74%. Memory grows
with ``theta_bins`` and the obstacle boundary; pruned and unpruned answers are identical.

Parameters
----------
grid : OccupancyGrid
max_range : float
    Maximum range, metres.
theta_bins : int
    Heading bins over the full turn (>= 1). The default is the accurate operating point; 108
    is the CDDT paper's (and range_libc's) setting.
prune : bool
    Prune at once (see ``prune``).
max_bytes : int
    Memory budget: when the structure's line table alone (``build_bytes``) needs more,
    ValueError is raised before anything is built. Default 4 GiB.

Every method may be called from several Python threads at once, ``prune`` too: queries in
flight finish on the unpruned structure, later ones use the pruned one.)")
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_range, int theta_bins,
                       bool prune, std::size_t max_bytes) {
             py::gil_scoped_release release;
             return CDDT(const_grid(g), max_range, theta_bins, prune, max_bytes);
           }), py::arg("grid"), py::arg("max_range"),
           py::arg("theta_bins") = CDDT::kDefaultThetaBins, py::arg("prune") = false,
           py::arg("max_bytes") = CDDT::kDefaultMaxBytes)
      .def_static("build_bytes", [](const std::shared_ptr<OccupancyGrid>& g, int theta_bins) {
             return CDDT::build_bytes(checked_grid(const_grid(g)), theta_bins);
           }, py::arg("grid"), py::arg("theta_bins") = CDDT::kDefaultThetaBins,
           "The least bytes a build needs (its line table), compared with ``max_bytes``.")
      .def("prune", [](CDDT& self, const py::object& free_obj) -> CDDT& {
             std::vector<std::uint8_t> free;
             if (!free_obj.is_none()) {
               py::array a = py::array::ensure(free_obj);
               if (!a || a.ndim() != 2 || a.shape(0) != self.grid().height() ||
                   a.shape(1) != self.grid().width())
                 throw py::value_error("free must be a bool array of the grid's shape (" +
                                       std::to_string(self.grid().height()) + ", " +
                                       std::to_string(self.grid().width()) + ")");
               free = nonzero_bytes(a);
             }
             py::gil_scoped_release release;
             self.prune(free);
             return self;
           }, py::arg("free") = py::none(), py::return_value_policy::reference_internal,
           R"(Removes the intervals that no query starting in a free cell answers with (PCDDT), in place.

Parameters
----------
free : array_like, shape (H, W), bool, optional
    Cells queries may start in (e.g. a map's known free space); by default every unoccupied
    cell. Answers to queries starting in these cells stay identical; other answers may not.

Returns
-------
CDDT
    ``self``. With the default ``free`` nothing can be removed, because touching obstacle
    cells are already merged into one interval and every gap between intervals is crossed
    through free cells; a smaller ``free`` prunes the intervals only it reaches.)")
      .def_property_readonly("pruned", &CDDT::pruned, "Whether ``prune`` has run.")
      .def_property_readonly("theta_bins", &CDDT::theta_bins, "Heading bins over the full turn.")
      .def_property_readonly("intervals", &CDDT::intervals, "Obstacle intervals stored.")
      .def("save", [](const CDDT& self, const std::filesystem::path& path) {
             self.save(path.string());
           }, py::arg("path"), R"(Writes the structure to ``path`` (with the grid's shape, resolution,
origin and a hash of its cells, so that ``load`` can refuse another grid).)")
      .def_static("load", [](const std::filesystem::path& path, const std::shared_ptr<OccupancyGrid>& g,
                             std::size_t max_bytes) {
             py::gil_scoped_release release;
             return CDDT::load(path.string(), const_grid(g), max_bytes);
           }, py::arg("path"), py::arg("grid"), py::arg("max_bytes") = CDDT::kDefaultMaxBytes,
           R"(Loads a structure written by ``save``.

Parameters
----------
path : str or os.PathLike
grid : OccupancyGrid
    The grid it was built for.
max_bytes : int
    Memory budget, as for the constructor, checked from the file's header before its arrays
    are read.

Raises
------
ValueError
    The file is not a CDDT file, is corrupt, was built for a grid of another shape,
    resolution, origin or content, or needs more than ``max_bytes``; the message names it.
OSError
    The file cannot be read (FileNotFoundError, IsADirectoryError, ... as its errno says).)");

}

}  // namespace rangelib::bindings
