// Binds FilterCore and the free functions of its parts (samplers, clusters, KLD, estimate).
#include "arrays.hpp"
#include "bindings.hpp"

#include "rangelib/counter_rng.hpp"
#include "rangelib/filter_core.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace rangelib::bindings {
namespace {

/// A read-only numpy view of a core buffer; the view holds the buffer, which the core never
/// writes while it is held.
py::array view(const FilterCore::Buffer& buffer, std::vector<py::ssize_t> shape, bool writeable = false) {
  auto* held = new FilterCore::Buffer(buffer);
  py::capsule owner(held, [](void* p) { delete static_cast<FilterCore::Buffer*>(p); });
  py::array a(py::dtype::of<double>(), shape, {}, buffer->data(), owner);
  if (!writeable) py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

py::array_t<std::int64_t> as_int64(const std::vector<std::uint32_t>& v, std::size_t n) {
  py::array_t<std::int64_t> out(static_cast<py::ssize_t>(n));
  std::int64_t* o = out.mutable_data();
  for (std::size_t i = 0; i < n; ++i) o[i] = v[i];
  return out;
}

py::tuple estimate_tuple(const PoseEstimate& e) {
  py::array_t<double> pose(3), cov({3, 3});
  std::copy(e.pose.begin(), e.pose.end(), pose.mutable_data());
  std::copy(e.covariance.begin(), e.covariance.end(), cov.mutable_data());
  return py::make_tuple(pose, cov, e.weight, e.clusters);
}

ClusterCells cells_of(double xy, double theta) {
  const ClusterCells cells{xy, theta};
  check_cells(cells);
  return cells;
}

DoubleArray weights_array(const py::handle& obj) { return vector_array(obj, "weights"); }

template <std::size_t>
using Double = double;

/// Binds FilterCore::predict with a noise model of as many parameters as `names`, each a
/// keyword argument in the order of Noise's fields.
template <class Noise, std::size_t... I>
void def_predict(py::class_<FilterCore>& core, const char* name, const char* const (&names)[sizeof...(I)],
                 const char* doc, std::index_sequence<I...>) {
  core.def(name, [](FilterCore& c, const Triple& delta, Double<I>... values, int threads) {
        py::gil_scoped_release release;
        c.predict(to_pose(delta), Noise{values...}, threads);
      }, py::arg("delta"), py::kw_only(), py::arg(names[I])..., py::arg("threads") = 0, doc);
}

template <class Noise, std::size_t N>
void def_predict(py::class_<FilterCore>& core, const char* name, const char* const (&names)[N],
                 const char* doc) {
  def_predict<Noise>(core, name, names, doc, std::make_index_sequence<N>());
}

ResamplePlan plan_of(const std::string& sampler, double threshold, double xy, double theta, double epsilon, double z,
                     std::size_t low, std::size_t high, std::size_t keep_modes, std::size_t mode_particles,
                     std::size_t wanted, double log_floor) {
  const ResamplePlan plan{sampler_named(sampler), threshold, {xy, theta}, epsilon, z, low, high,
                          KeptModes{keep_modes, mode_particles, wanted, log_floor}};
  check_plan(plan);
  return plan;
}

constexpr const char* kEstimateDoc = R"(Returns (pose (3,), covariance (3, 3), weight share, clusters).)";

}  // namespace

void bind_filter_core(py::module_& m) {
  py::class_<ResamplePlan>(m, "ResamplePlan", R"(How an update resamples (``FilterCore.update``, ``FilterCore.resample_by``).

When the ESS falls below ``threshold * N``: a draw by ``sampler`` of KLD-sampling's count (the
cluster buckets of a draw of ``high``, ``epsilon`` and ``z``, within [``low``, ``high``]; N when
``high <= low``), topped up by the kept modes as ``FilterCore.resample`` takes them.)")
      .def(py::init(&plan_of), py::arg("sampler"), py::kw_only(), py::arg("threshold"), py::arg("cell_xy"),
           py::arg("cell_theta"), py::arg("epsilon"), py::arg("z"), py::arg("low"), py::arg("high"),
           py::arg("keep_modes") = 0, py::arg("mode_particles") = 100, py::arg("wanted") = 0,
           py::arg("log_floor") = 100.0)
      .def_property_readonly("threshold", [](const ResamplePlan& p) { return p.threshold; },
                             "The ESS share of N below which an update resamples.");

  py::class_<FilterCore> core(m, "FilterCore", R"(The particle filter's state and step in C++.

Particles (N, 3) and normalized weights (N,) stay in C++ between steps; ``particles`` and
``weights`` are read-only numpy views of the state of their time (the core never writes a buffer
a view holds). Random numbers are Philox4x32-10 blocks keyed by (seed, stream, particle): every
call that draws takes the next stream, so results repeat for a seed and never depend on
``threads`` (0 = all cores).

Parameters
----------
seed : int
    Key of the generator, 0 <= seed < 2**64.)");
  def_predict<GaussianNoise>(core, "predict_gaussian", {"sigma_x", "sigma_y", "sigma_theta", "k_trans", "k_rot"},
                             "predict with Gaussian noise on (dx, dy, dtheta): stds sigma + k * (distance or angle moved).");
  def_predict<OdometryNoise>(core, "predict_odometry", {"alpha1", "alpha2", "alpha3", "alpha4"},
                             "predict by sample_motion_model_odometry (Probabilistic Robotics table 5.6), metres.");
  core.def(py::init<std::uint64_t>(), py::arg("seed"))
      .def_property_readonly("size", &FilterCore::size, "The number of particles N.")
      .def_property_readonly("seed", &FilterCore::seed)
      .def_property_readonly("streams", &FilterCore::streams,
                             "Streams drawn so far; the next draw takes this one.")
      .def_property_readonly("particles", [](const FilterCore& c) {
             return view(c.particles(), {py::ssize_t(c.size()), 3});
           }, "Read-only view (N, 3): x, y metres, heading radians in [-pi, pi).")
      .def_property_readonly("weights", [](const FilterCore& c) {
             return view(c.weights(), {py::ssize_t(c.size())});
           }, "Read-only view (N,) of the normalized weights.")
      .def_property_readonly("ess", &FilterCore::ess, "1 / sum(w^2) of the weights.")
      .def("log_likelihoods", [](FilterCore& c) {
             // A writable view of the scratch a kernel fills, valid until the next call; it holds the core.
             py::array a(py::dtype::of<double>(), {py::ssize_t(c.size())}, {}, c.log_likelihoods(), py::cast(&c));
             return a;
           }, "A writable view (N,) of the scratch weigh() reads: fill it with per-particle log-likelihoods.")
      .def("set_particles", [](FilterCore& c, const py::object& poses) {
             const DoubleArray p = poses_array(poses);
             c.set_particles(p.data(), std::size_t(p.shape(0)));
           }, py::arg("poses"), "Particles (N, 3), weights uniform, headings wrapped.")
      .def("set_weights", [](FilterCore& c, const py::object& w) {
             const DoubleArray a = weights_array(w);
             c.set_weights(a.data(), std::size_t(a.shape(0)));
           }, py::arg("weights"), "Weights (N,), >= 0 with a finite positive sum; stored normalized.")
      .def("predict", [](FilterCore& c, const Triple& delta, int threads) {
             py::gil_scoped_release release;
             c.predict(to_pose(delta), threads);
           }, py::arg("delta"), py::kw_only(), py::arg("threads") = 0,
           "Moves every particle by the increment delta (dx, dy, dtheta), robot frame, exactly.")
      .def("weigh", [](FilterCore& c, int threads) -> py::object {
             double log_mean = 0.0;
             bool finite;
             {
               py::gil_scoped_release release;
               finite = c.weigh(&log_mean, threads);
             }
             return finite ? py::object(py::float_(log_mean)) : py::object(py::none());
           }, py::kw_only(), py::arg("threads") = 0,
           "Weights times exp(log_likelihoods()), normalized; the log of the weighted mean "
           "likelihood, or None when no weight was finite and positive (weights reset to uniform).")
      .def("update", [](FilterCore& c, const ResamplePlan& plan, int threads) {
             UpdateResult r;
             {
               py::gil_scoped_release release;
               r = c.update(plan, threads);
             }
             return py::make_tuple(r.finite ? py::object(py::float_(r.log_mean)) : py::object(py::none()), r.resampled);
           }, py::arg("plan"), py::kw_only(), py::arg("threads") = 0,
           "weigh(), then resample_by(plan) when the ESS falls below plan's threshold * N, in one call. "
           "Returns (weigh()'s answer, whether it resampled).")
      .def("resample_by", [](FilterCore& c, const ResamplePlan& plan, std::optional<std::size_t> count, int threads) {
             py::gil_scoped_release release;
             return count ? c.resample(plan.sampler, *count, plan.kept, plan.cells, threads) : c.resample(plan, threads);
           }, py::arg("plan"), py::kw_only(), py::arg("count") = py::none(), py::arg("threads") = 0,
           "Resamples by the plan whatever the ESS: a draw of its KLD count (or of ``count``), topped up by "
           "its kept modes as resample() does; resample()'s answer.")
      .def("kld_count", [](FilterCore& c, const std::string& sampler, std::size_t draw, double xy, double theta,
                           double epsilon, double z, std::size_t low, std::size_t high, int threads) {
             const Sampler s = sampler_named(sampler);
             const ClusterCells cells = cells_of(xy, theta);
             py::gil_scoped_release release;
             return c.kld_count(s, draw, cells, epsilon, z, low, high, threads);
           }, py::arg("sampler"), py::arg("draw"), py::kw_only(), py::arg("cell_xy"), py::arg("cell_theta"),
           py::arg("epsilon"), py::arg("z"), py::arg("low"), py::arg("high"), py::arg("threads") = 0,
           "KLD-sampling's count: kld_particles of the cluster buckets a draw of `draw` fills.")
      .def("draw", [](FilterCore& c, const std::string& sampler, std::size_t count, int threads) {
             const Sampler s = sampler_named(sampler);
             std::vector<std::uint32_t> out(count);
             {
               py::gil_scoped_release release;
               c.draw_indices(s, count, out.data(), threads);
             }
             return as_int64(out, count);
           }, py::arg("sampler"), py::arg("count"), py::kw_only(), py::arg("threads") = 0,
           "Indices (count,) of a draw by the sampler; the particles are unchanged.")
      .def("resample", [](FilterCore& c, const std::string& sampler, std::size_t count, std::size_t keep_modes,
                          std::size_t mode_particles, std::size_t wanted, double log_floor, double xy,
                          double theta, int threads) {
             const Sampler s = sampler_named(sampler);
             const ClusterCells cells = cells_of(xy, theta);
             py::gil_scoped_release release;
             return c.resample(s, count, KeptModes{keep_modes, mode_particles, wanted, log_floor}, cells, threads);
           }, py::arg("sampler"), py::arg("count"), py::kw_only(), py::arg("keep_modes") = 0,
           py::arg("mode_particles") = 100, py::arg("wanted") = 0, py::arg("log_floor") = 100.0,
           py::arg("cell_xy") = 0.5, py::arg("cell_theta") = 0.17453292519943295, py::arg("threads") = 0,
           R"(Replaces the particles by a draw of ``count``, topped up by the kept modes: of the
``keep_modes`` heaviest clusters within ``log_floor`` of the heaviest in log weight, each gets at
least ``min(mode_particles, wanted // keep_modes)`` particles drawn from its members. Returns
True when the kept modes weighted each particle by its cluster's share, False for uniform weights.)")
      .def("replace", [](FilterCore& c, const py::object& indices, const py::object& poses) {
             const py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> idx(indices);
             const DoubleArray p = poses_array(poses);
             if (idx.ndim() != 1 || idx.shape(0) != p.shape(0))
               throw py::value_error("replace needs one pose per index");
             c.replace(idx.data(), std::size_t(idx.shape(0)), p.data());
           }, py::arg("indices"), py::arg("poses"),
           "Particles at indices become poses (M, 3); their weights 1 / N, then all normalized.")
      .def("estimate", [](FilterCore& c, bool cluster, double xy, double theta, int threads) {
             const ClusterCells cells = cells_of(xy, theta);
             PoseEstimate e;
             {
               py::gil_scoped_release release;
               e = c.estimate(cluster, cells, threads);
             }
             return estimate_tuple(e);
           }, py::arg("cluster"), py::kw_only(), py::arg("cell_xy") = 0.5,
           py::arg("cell_theta") = 0.17453292519943295, py::arg("threads") = 0, kEstimateDoc);

  m.def("philox4x32", [](std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
         const auto w = philox4x32(seed, stream, index);
         return py::make_tuple(w[0], w[1], w[2], w[3]);
       }, py::arg("seed"), py::arg("stream"), py::arg("index"),
       "The Philox4x32-10 block of counter (index, stream) under key seed: four 32-bit words.");
  m.def("sampler_uniforms", [](std::uint64_t seed, std::uint64_t stream, std::size_t count) {
         py::array_t<double> out(static_cast<py::ssize_t>(count));
         for (std::size_t i = 0; i < count; ++i) out.mutable_data()[i] = sampler_uniform(seed, stream, i);
         return out;
       }, py::arg("seed"), py::arg("stream"), py::arg("count"),
       "The uniforms in [0, 1) a sampler of that stream takes (systematic: the first as its offset).");
  m.def("draw", [](const std::string& sampler, const py::object& weights, std::size_t n,
                   std::uint64_t seed, std::uint64_t stream, int threads) {
         const Sampler s = sampler_named(sampler);
         const DoubleArray w = weights_array(weights);
         std::vector<std::uint32_t> out(n);
         {
           py::gil_scoped_release release;
           DrawScratch scratch;
           draw(s, w.data(), std::size_t(w.shape(0)), n, seed, stream, out.data(), scratch, threads);
         }
         return as_int64(out, n);
       }, py::arg("sampler"), py::arg("weights"), py::arg("n"), py::kw_only(), py::arg("seed"),
       py::arg("stream"), py::arg("threads") = 0,
       "n indices drawn by the sampler from weights (M,) (any positive scale) -> (n,) int64.");
  m.def("draw_counts", [](const std::string& sampler, const py::object& weights, std::size_t n,
                          std::uint64_t seed, std::uint64_t stream, int threads) {
         const Sampler s = sampler_named(sampler);
         const DoubleArray w = weights_array(weights);
         const std::size_t size = std::size_t(w.shape(0));
         std::vector<std::uint32_t> counts(size);
         {
           py::gil_scoped_release release;
           DrawScratch scratch;
           draw_counts(s, w.data(), size, n, seed, stream, counts.data(), scratch, threads);
         }
         return as_int64(counts, size);
       }, py::arg("sampler"), py::arg("weights"), py::arg("n"), py::kw_only(), py::arg("seed"),
       py::arg("stream"), py::arg("threads") = 0,
       "How many times draw() with the same arguments picks each particle -> (M,) int64.");
  m.def("cluster_labels", [](const py::object& poses, double xy, double theta, int threads) {
         const DoubleArray p = poses_array(poses);
         const ClusterCells cells = cells_of(xy, theta);
         Clusters clusters;
         {
           py::gil_scoped_release release;
           clusters.label(p.data(), std::size_t(p.shape(0)), cells, threads);
         }
         return as_int64(clusters.labels(), std::size_t(p.shape(0)));
       }, py::arg("poses"), py::arg("cell_xy"), py::arg("cell_theta"), py::kw_only(), py::arg("threads") = 0,
       "Cluster of each pose (N, 3): buckets of cell_xy x cell_xy x cell_theta joined when "
       "neighbours (26-connectivity, heading wrapping) -> (N,) int64, numbered from 0.");
  m.def("occupied_buckets", [](const py::object& poses, double xy, double theta, int threads) {
         const DoubleArray p = poses_array(poses);
         const ClusterCells cells = cells_of(xy, theta);
         Clusters clusters;
         py::gil_scoped_release release;
         return clusters.bucket(p.data(), std::size_t(p.shape(0)), cells, threads);
       }, py::arg("poses"), py::arg("cell_xy"), py::arg("cell_theta"), py::kw_only(), py::arg("threads") = 0,
       "How many cluster buckets the poses (N, 3) occupy.");
  m.def("kld_particles", &kld_particles, py::arg("bins"), py::arg("epsilon"), py::arg("z"), py::arg("low"),
        py::arg("high"), "KLD-sampling's particle count for `bins` occupied bins (Fox 2003), in [low, high].");
  m.def("estimate_pose", [](const py::object& poses, const py::object& weights, bool cluster, double xy,
                            double theta, int threads) {
         const DoubleArray p = poses_array(poses);
         const DoubleArray w = weights_array(weights);
         if (w.shape(0) != p.shape(0)) throw py::value_error("one weight per pose is needed");
         const ClusterCells cells = cells_of(xy, theta);
         Clusters clusters;
         PoseEstimate e;
         {
           py::gil_scoped_release release;
           e = estimate_pose(p.data(), w.data(), std::size_t(p.shape(0)), cluster, cells, clusters, threads);
         }
         return estimate_tuple(e);
       }, py::arg("poses"), py::arg("weights"), py::arg("cluster"), py::kw_only(), py::arg("cell_xy") = 0.5,
       py::arg("cell_theta") = 0.17453292519943295, py::arg("threads") = 0,
       "Weighted mean (circular heading) and covariance of all poses, or of the heaviest cluster. "
       "Returns (pose (3,), covariance (3, 3), weight share, clusters).");
}

}  // namespace rangelib::bindings
