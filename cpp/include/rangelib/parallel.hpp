// The one parallel loop every batched call uses.
#pragma once

#include <cstddef>
#include <functional>

namespace rangelib {

/// Number of hardware threads (at least 1).
int hardware_threads();

/// Throws std::invalid_argument unless `threads` is a thread count: >= 0, 0 meaning all cores.
void check_threads(int threads);

/// The threads a call over n items runs on: `threads` (0 = all hardware threads), at most n;
/// checked by check_threads.
std::size_t thread_count(int threads, std::size_t n);

/// Calls body(begin, end) over disjoint chunks covering [0, n), on `threads` threads
/// (0 = all hardware threads; checked by check_threads). Chunks are handed out dynamically,
/// since rays differ in cost; each index is computed by exactly one call, so results never
/// depend on the thread count.
/// An exception thrown by `body` is rethrown here after all threads stop.
void parallel_for(std::size_t n, int threads,
                  const std::function<void(std::size_t, std::size_t)>& body);

/// parallel_for over [0, n) in chunks of whole blocks of `block` indices (block > 0): every
/// chunk but the one that ends at n is a multiple of `block` long, and a call of at most one
/// block stays on the calling thread. Each thread starts on a contiguous share of the chunks of
/// its own (the calling thread on the first), then helps with the others': neighbouring
/// indices stay on one core, for a kernel whose neighbours read the same data (poses in tile
/// order).
void parallel_for_blocks(std::size_t n, std::size_t block, int threads,
                         const std::function<void(std::size_t, std::size_t)>& body);

}  // namespace rangelib
