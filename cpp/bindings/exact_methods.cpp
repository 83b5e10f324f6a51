// Binds the exact methods, built from a grid and a maximum range alone: Bresenham and
// RayMarching.
#include "bindings.hpp"
#include "queries.hpp"

#include "rangelib/bresenham.hpp"
#include "rangelib/ray_marching.hpp"

#include <memory>
#include <string>

namespace rangelib::bindings {
namespace {

/// A method built from a grid and a maximum range alone.
template <class M>
void bind_grid_method(py::module_& m, const char* name, const std::string& summary) {
  static const std::string doc = summary + R"(

Parameters
----------
grid : OccupancyGrid
max_range : float
    Maximum range, metres.)";
  bind_queries<M>(m, name, doc.c_str())
      .def(py::init([](const std::shared_ptr<OccupancyGrid>& g, double max_range) {
             return M(const_grid(g), max_range);
           }), py::arg("grid"), py::arg("max_range"));
}

}  // namespace

void bind_exact_methods(py::module_& m) {
  bind_grid_method<Bresenham>(m, "Bresenham", "Exact cell-by-cell ray walk (BL).");
  bind_grid_method<RayMarching>(m, "RayMarching",
                                "Ray marching on a distance transform (RM), exact at walls. "
                                "Built with AVX2 (the default -march=native build on x86-64), "
                                "batched calls march eight rays at a time in vector lanes, with "
                                "the same answers as single calls.");
}

}  // namespace rangelib::bindings
