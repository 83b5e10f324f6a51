#include "rangelib/parallel.hpp"

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <new>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace rangelib {
namespace {

/// One parallel_for: [0, n) in chunks of `chunk`, the chunks in contiguous shares (one, or one
/// per thread). A thread takes the chunks of its own share in order, then those left in the
/// next shares, each from an atomic counter: every chunk runs once, on whichever thread asks
/// first.
struct Job {
  Job(const std::function<void(std::size_t, std::size_t)>& b, std::size_t count, std::size_t c,
      std::size_t shares)
      : body(&b), n(count), chunk(c), chunks((count + c - 1) / c), next(shares) {
    for (std::size_t i = 0; i < shares; ++i) next[i] = first(i);
  }

  const std::function<void(std::size_t, std::size_t)>* body;
  std::size_t n, chunk, chunks;
  std::vector<std::atomic<std::size_t>> next;  // each share's next chunk
  std::atomic<long> seats{0};  // pool workers that may still join
  std::exception_ptr error;  // the first exception thrown; the others stop taking chunks
  std::mutex error_mutex;

  /// The first chunk of share i (`chunks` for i = the number of shares).
  std::size_t first(std::size_t i) const { return i * chunks / next.size(); }

  /// Runs chunks, starting with share `seat` modulo the number of shares.
  void work(std::size_t seat) {
    const std::size_t shares = next.size();
    try {
      for (std::size_t k = 0; k < shares; ++k) {
        const std::size_t i = (seat + k) % shares, end = first(i + 1);
        for (std::size_t c; (c = next[i].fetch_add(1)) < end;)
          (*body)(c * chunk, std::min(n, (c + 1) * chunk));
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!error) error = std::current_exception();
      for (auto& share : next) share = chunks;
    }
  }
};

thread_local bool in_worker = false;

/// Starts a thread running f, detached or into `joinable`; false if the system refuses one
/// (out of threads or memory): the callers go on with the threads they have.
template <class F>
bool start_thread(F&& f, bool detach, std::vector<std::thread>* joinable = nullptr) {
  try {
    std::thread t(std::forward<F>(f));
    if (detach)
      t.detach();
    else
      joinable->push_back(std::move(t));  // capacity reserved: cannot throw
    return true;
  } catch (const std::system_error&) {
    return false;
  }
}

/// Spins until done() or about `micros` have passed; true if done. Between rounds of pauses it
/// yields: on a machine with more runnable threads than cores, the thread it waits for may be
/// the one its spinning keeps off the core (at no cost when a core is idle).
template <class Done>
bool spin_until(Done&& done, int micros) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::microseconds(micros);
  for (;;) {
    for (int i = 0; i < 64; ++i) {
      if (done()) return true;
      __builtin_ia32_pause();
    }
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::yield();
  }
}

/// Worker threads kept between calls: starting and joining a thread per call cost ~60 us, a
/// tenth of a 1000 x 100 sensor-model call, and waking a sleeping one takes from ~15 us to, on
/// a virtual machine whose idle core has to be woken too, longer than a 0.3 ms call. So, as
/// OpenMP runtimes do, a worker spins (kSpinMicros, yielding between rounds) after a job before
/// it sleeps, long enough to span the Python work between a filter step's calls and between
/// steps (a 10,000 x 60 likelihood field call on two threads after 0.2-0.5 ms of other work:
/// 0.25 ms with this spin, 0.29 with one of 50 us), and the caller spins as long waiting for
/// the workers. A worker joins a job when it wakes; once the caller has run out of chunks it
/// closes the job, and waits only for the workers that joined: one that wakes late (a busy
/// machine, a call shorter than a wake-up) costs the call nothing.
/// Joining and closing are two sequentially consistent atomics each side (a worker counts
/// itself active, then reads the job; the caller clears the job, then reads the count), so
/// the caller never takes the mutex that a waking worker holds. One job at a time: its caller
/// holds `busy`.
class Pool {
 public:
  std::mutex busy;

  /// Runs `job` on the calling thread and up to `helpers` workers (as many as the system lets
  /// it start and as wake up before the chunks run out); returns when all have finished.
  void run(Job& job, std::size_t helpers) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      while (workers_ < helpers) {
        if (!start_thread([this] { serve(); }, true)) break;
        ++workers_;
      }
      job.seats = long(std::min(helpers, workers_));
      job_ = &job;
      ++generation_;
    }
    wake_.notify_all();
    job.work(0);
    job_ = nullptr;  // closed: from here on no worker joins
    if (spin_until([&] { return active_ == 0; }, kSpinMicros)) return;
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return active_ == 0; });
  }

 private:
  static constexpr int kSpinMicros = 1000;

  void serve() {
    in_worker = true;
    std::uint64_t seen = 0;
    for (;;) {
      spin_until([&] { return generation_ != seen; }, kSpinMicros);
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return generation_ != seen; });
        seen = generation_;
      }
      ++active_;  // before reading the job: its caller waits for this worker if it sees it
      Job* job = job_;
      const long seat = job ? job->seats.fetch_sub(1) : 0;  // 1 .. helpers: a share each
      if (seat > 0) job->work(std::size_t(seat));
      if (--active_ == 0) {
        std::lock_guard<std::mutex> lock(mutex_);  // so that a caller about to sleep hears it
        done_.notify_one();
      }
    }
  }

  std::mutex mutex_;  // orders the sleeps and wake-ups
  std::condition_variable wake_, done_;
  std::size_t workers_ = 0;  // started, detached: the pool lives until the process ends
  std::atomic<Job*> job_{nullptr};            // the open job, null once its caller closed it
  std::atomic<std::size_t> active_{0};        // workers inside a job (joined or deciding to)
  std::atomic<std::uint64_t> generation_{0};  // jobs started
};

std::mutex pool_mutex;
Pool* pool = nullptr;  // never destroyed: its detached workers may outlive static destructors

Pool& the_pool() {
  std::lock_guard<std::mutex> lock(pool_mutex);
  if (!pool) {
    static const bool registered = [] {
      // A forked child has none of the parent's threads: it starts a pool of its own.
      return pthread_atfork(nullptr, nullptr, [] {
               new (&pool_mutex) std::mutex;
               pool = nullptr;
             }) == 0;
    }();
    (void)registered;
    pool = new Pool;
  }
  return *pool;
}

}  // namespace

int hardware_threads() { return std::max(1u, std::thread::hardware_concurrency()); }

void check_threads(int threads) {
  if (threads < 0)
    throw std::invalid_argument("threads must be >= 0 (0 = all cores), got " +
                                std::to_string(threads));
}

namespace {

/// Runs body over [0, n) on t threads (0 < t <= n) in about 16 chunks per thread: fine enough to
/// balance, coarse enough to keep the counters cold; in `shares` shares (see Job).
void run(std::size_t n, std::size_t t, std::size_t shares,
         const std::function<void(std::size_t, std::size_t)>& body) {
  if (t == 1) {
    body(0, n);
    return;
  }
  Job job(body, n, std::max<std::size_t>(1, n / (t * 16)), shares);
  Pool* shared = in_worker ? nullptr : &the_pool();
  std::unique_lock<std::mutex> use;
  if (shared) use = std::unique_lock<std::mutex>(shared->busy, std::try_to_lock);
  if (use.owns_lock()) {
    shared->run(job, t - 1);
  } else {  // the pool is busy (another caller, or a call from inside a job): threads of its own
    std::vector<std::thread> helpers;
    helpers.reserve(t - 1);
    for (std::size_t i = 1; i < t; ++i)
      if (!start_thread([&job, i] { job.work(i); }, false, &helpers)) break;
    job.work(0);
    for (auto& h : helpers) h.join();
  }
  if (job.error) std::rethrow_exception(job.error);
}

}  // namespace

std::size_t thread_count(int threads, std::size_t n) {
  check_threads(threads);
  return std::min<std::size_t>(threads > 0 ? threads : hardware_threads(), n);
}

void parallel_for(std::size_t n, int threads,
                  const std::function<void(std::size_t, std::size_t)>& body) {
  const std::size_t t = thread_count(threads, n);
  if (n > 0) run(n, t, 1, body);
}

void parallel_for_blocks(std::size_t n, std::size_t block, int threads,
                         const std::function<void(std::size_t, std::size_t)>& body) {
  const std::size_t blocks = (n + block - 1) / block, t = thread_count(threads, blocks);
  if (blocks == 0) return;
  run(blocks, t, t, [&](std::size_t b, std::size_t e) { body(b * block, std::min(n, e * block)); });
}

}  // namespace rangelib
