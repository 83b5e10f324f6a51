// Binds GiantLUT.
#include "arrays.hpp"
#include "bindings.hpp"
#include "queries.hpp"

#include "rangelib/giant_lut.hpp"

#include <pybind11/stl/filesystem.h>

#include <cstddef>
#include <filesystem>
#include <memory>

namespace rangelib::bindings {

void bind_giant_lut(py::module_& m) {
  bind_queries<GiantLUT>(m, "GiantLUT", R"(Giant lookup table (GLT): a range per cell and heading bin.

Ranges from each cell's centre are stored as uint16 (``2 * H * W * theta_bins`` bytes); a query
takes the nearest heading bin and corrects for its offset from the cell's centre.

Parameters
----------
grid : OccupancyGrid
max_range : float
    Maximum range, metres.
theta_bins : int
    Heading bins over the full turn (>= 1).
max_bytes : int
    Memory budget; a table (plus build scratch) above it raises ValueError before anything
    is allocated. Default 4 GiB.)")
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_range, int theta_bins,
                       std::size_t max_bytes) {
             py::gil_scoped_release release;
             return GiantLUT(const_grid(g), max_range, theta_bins, max_bytes);
           }), py::arg("grid"), py::arg("max_range"),
           py::arg("theta_bins") = GiantLUT::kDefaultThetaBins,
           py::arg("max_bytes") = GiantLUT::kDefaultMaxBytes)
      .def_static("build_bytes", [](const std::shared_ptr<OccupancyGrid>& g, int theta_bins) {
             return GiantLUT::build_bytes(checked_grid(const_grid(g)), theta_bins);
           }, py::arg("grid"), py::arg("theta_bins") = GiantLUT::kDefaultThetaBins,
           "Bytes a build needs (table plus scratch), compared with ``max_bytes``.")
      .def_property_readonly("theta_bins", &GiantLUT::theta_bins, "Heading bins over the full turn.")
      .def("save", [](const GiantLUT& self, const std::filesystem::path& path) {
             self.save(path.string());
           }, py::arg("path"), "Writes the table to ``path`` (see ``CDDT.save``).")
      .def_static("load", [](const std::filesystem::path& path, const std::shared_ptr<OccupancyGrid>& g,
                             std::size_t max_bytes) {
             return GiantLUT::load(path.string(), const_grid(g), max_bytes);
           }, py::arg("path"), py::arg("grid"), py::arg("max_bytes") = GiantLUT::kDefaultMaxBytes,
           "Loads a table written by ``save`` for ``grid`` (errors as ``CDDT.load``).");
}

}  // namespace rangelib::bindings
