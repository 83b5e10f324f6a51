// Google Benchmark microbenchmarks of every method's batched calls, each iteration timing a whole
// batch (a clock read per ray costs ~40 ns and hides memory-level parallelism).
//
//   rangelib_bench --map=PATH.png [--max-range-cells=500] [--theta-bins=108] [benchmark flags]
//
// The map may also come from RANGELIB_BENCH_MAP. Dark pixels (< 128) are occupied, the image's
// top row is the grid's last row, 0.05 m per cell. Queries: uniform over the map rectangle with
// uniform headings (seeded), and the CDDT paper's grid pattern (every 10th cell, 40 headings).
#include "rangelib/batch.hpp"
#include "rangelib/beam_sensor_model.hpp"
#include "rangelib/bresenham.hpp"
#include "rangelib/cddt.hpp"
#include "rangelib/giant_lut.hpp"
#include "rangelib/ray_marching.hpp"

#include <benchmark/benchmark.h>
#include <png.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

using namespace rangelib;

namespace {

constexpr double kResolution = 0.05;

struct Settings {
  std::string map;
  double max_range_cells = 500;
  int theta_bins = 108;
};

std::shared_ptr<const OccupancyGrid> load_png(const std::string& path) {
  png_image image;
  std::memset(&image, 0, sizeof image);
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str()))
    throw std::runtime_error("cannot read " + path + ": " + image.message);
  image.format = PNG_FORMAT_GRAY;
  std::vector<png_byte> grey(PNG_IMAGE_SIZE(image));
  if (!png_image_finish_read(&image, nullptr, grey.data(), 0, nullptr))
    throw std::runtime_error("cannot decode " + path + ": " + image.message);
  const int h = int(image.height), w = int(image.width);
  std::vector<std::uint8_t> occupied(std::size_t(h) * w);
  for (int r = 0; r < h; ++r)  // image row 0 is the top, grid row 0 the bottom
    for (int c = 0; c < w; ++c)
      occupied[std::size_t(r) * w + c] = grey[std::size_t(h - 1 - r) * w + c] < 128;
  return std::make_shared<OccupancyGrid>(std::move(occupied), h, w, kResolution, Pose2{});
}

/// Uniform poses over the grid's world rectangle, uniform headings.
std::vector<double> random_poses(const OccupancyGrid& g, std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> x(0, g.width() * kResolution), y(0, g.height() * kResolution),
      theta(-M_PI, M_PI);
  std::vector<double> p(3 * n);
  for (std::size_t i = 0; i < n; ++i) p[3 * i] = x(rng), p[3 * i + 1] = y(rng), p[3 * i + 2] = theta(rng);
  return p;
}

/// The CDDT paper's pattern: the centre of every 10th cell in each direction, heading 0.
std::vector<double> grid_pattern(const OccupancyGrid& g) {
  std::vector<double> p;
  for (int r = 0; r < g.height(); r += 10)
    for (int c = 0; c < g.width(); c += 10)
      p.insert(p.end(), {(c + 0.5) * kResolution, (r + 0.5) * kResolution, 0.0});
  return p;
}

template <class M>
void register_method(const std::string& name, std::shared_ptr<M> m) {
  const OccupancyGrid& g = m->grid();
  auto random = std::make_shared<std::vector<double>>(random_poses(g, 1000000, 1));
  auto pattern = std::make_shared<std::vector<double>>(grid_pattern(g));
  auto fan_poses = std::make_shared<std::vector<double>>(random_poses(g, 1000, 2));
  auto fan = std::make_shared<std::vector<double>>(100);
  for (int j = 0; j < 100; ++j) (*fan)[j] = -M_PI / 2 + M_PI * j / 99;
  auto pattern_angles = std::make_shared<std::vector<double>>(40);
  for (int j = 0; j < 40; ++j) (*pattern_angles)[j] = 2 * M_PI * j / 40;

  for (int threads : {1, 2}) {
    const std::string suffix = "/threads:" + std::to_string(threads);
    benchmark::RegisterBenchmark((name + "/calc_range_many_random" + suffix).c_str(),
                                 [=](benchmark::State& st) {
      const std::size_t n = random->size() / 3;
      std::vector<float> out(n);
      for (auto _ : st) {
        calc_range_many(*m, random->data(), n, out.data(), threads);
        benchmark::DoNotOptimize(out.data());
      }
      st.SetItemsProcessed(st.iterations() * n);
    })->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "/grid_pattern_40_angles" + suffix).c_str(),
                                 [=](benchmark::State& st) {
      const std::size_t n = pattern->size() / 3, k = pattern_angles->size();
      std::vector<float> out(n * k);
      for (auto _ : st) {
        calc_range_repeat_angles(*m, pattern->data(), n, pattern_angles->data(), k, out.data(), threads);
        benchmark::DoNotOptimize(out.data());
      }
      st.SetItemsProcessed(st.iterations() * n * k);
    })->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "/repeat_angles_1000x100" + suffix).c_str(),
                                 [=](benchmark::State& st) {
      std::vector<float> out(1000 * 100);
      for (auto _ : st) {
        calc_range_repeat_angles(*m, fan_poses->data(), 1000, fan->data(), 100, out.data(), threads);
        benchmark::DoNotOptimize(out.data());
      }
      st.SetItemsProcessed(st.iterations() * 1000 * 100);
    })->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((name + "/eval_sensor_model_1000x100" + suffix).c_str(),
                                 [=](benchmark::State& st) {
      const std::size_t t = 201;
      std::vector<double> likelihoods(t * t, 1.0), observed(100, 5.0), out(1000);
      const SensorTable table(likelihoods.data(), t);  // prepared once, as a filter does
      const SensorModelParams params{kResolution, Pose2{}, 1.0, true};
      for (auto _ : st) {
        eval_sensor_model(*m, fan_poses->data(), 1000, fan->data(), 100, observed.data(), table,
                          params, out.data(), threads);
        benchmark::DoNotOptimize(out.data());
      }
      st.SetItemsProcessed(st.iterations() * 1000 * 100);
    })->Unit(benchmark::kMillisecond)->UseRealTime();
  }
}

/// Takes our flags out of argv (Google Benchmark rejects flags it does not know).
Settings parse(int& argc, char** argv) {
  Settings s;
  if (const char* env = std::getenv("RANGELIB_BENCH_MAP")) s.map = env;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&](const char* flag) { return a.rfind(flag, 0) == 0 ? a.substr(std::strlen(flag)) : ""; };
    if (!value("--map=").empty()) s.map = value("--map=");
    else if (!value("--max-range-cells=").empty()) s.max_range_cells = std::stod(value("--max-range-cells="));
    else if (!value("--theta-bins=").empty()) s.theta_bins = std::stoi(value("--theta-bins="));
    else argv[kept++] = argv[i];
  }
  argc = kept;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const Settings s = parse(argc, argv);
  benchmark::Initialize(&argc, argv);
  if (s.map.empty()) {
    std::cerr << "usage: rangelib_bench --map=PATH.png [--max-range-cells=500] [--theta-bins=108]"
                 " [benchmark flags]   (or set RANGELIB_BENCH_MAP)\n";
    return 2;
  }
  const auto grid = load_png(s.map);
  const double max_range = s.max_range_cells * kResolution;
  register_method("BL", std::make_shared<Bresenham>(grid, max_range));
  register_method("RM", std::make_shared<RayMarching>(grid, max_range));
  register_method("CDDT", std::make_shared<CDDT>(grid, max_range, s.theta_bins));
  register_method("PCDDT", std::make_shared<CDDT>(grid, max_range, s.theta_bins, true));
  register_method("GLT", std::make_shared<GiantLUT>(grid, max_range, s.theta_bins));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
