// The resamplers of a weighted particle set (Probabilistic Robotics section 4.3.4): each draws
// n indices, particle j picked n * w_j times in expectation; their random numbers are the
// counter-based generator's blocks (seed, stream, i), so a draw does not depend on threads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace rangelib {

enum class Sampler { multinomial, systematic, stratified, residual };

/// The sampler called `name` ("multinomial", "systematic", "stratified", "residual"); throws
/// std::invalid_argument for another.
Sampler sampler_named(const std::string& name);

/// The uniform in [0, 1) a sampler of stream `stream` takes as its i-th: systematic takes i = 0
/// as its offset, the others one per position.
double sampler_uniform(std::uint64_t seed, std::uint64_t stream, std::size_t i);

/// Scratch a draw keeps between calls (no allocation once warm).
struct DrawScratch {
  std::vector<double> cumulative, residual;
  std::vector<std::uint64_t> below;
  std::vector<std::uint32_t> indices, ends;
};

/// Draws n indices into `out` (n) from weights w (m, any positive scale; throws
/// std::invalid_argument unless their sum is finite and > 0):
/// - multinomial: n independent positions, each located in the cumulative weights;
/// - systematic (low variance, table 4.4): positions (u + i) / n for one offset u;
/// - stratified: positions (u_i + i) / n;
/// - residual: floor(n w_j) copies of each, the rest multinomial on the remainders.
/// A position p picks the first j whose cumulative weight exceeds p (the last past them all).
/// Every draw and draw_counts leaves w's normalised cumulative weights in scratch.cumulative:
/// `cumulated` says that they are there already (the last call drew from the same w), so that
/// a second draw from the same weights does not add them up again.
void draw(Sampler s, const double* w, std::size_t m, std::size_t n, std::uint64_t seed,
          std::uint64_t stream, std::uint32_t* out, DrawScratch& scratch, int threads,
          bool cumulated = false);

/// How many times draw() would pick each particle, into counts (m): the same draw; systematic
/// in O(m) for any n (KLD-sampling's draws are many times the particles).
void draw_counts(Sampler s, const double* w, std::size_t m, std::size_t n, std::uint64_t seed,
                 std::uint64_t stream, std::uint32_t* counts, DrawScratch& scratch, int threads);

}  // namespace rangelib
