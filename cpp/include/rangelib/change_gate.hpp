// Calls that read a structure, against the rare change that replaces it (CDDT::prune), from any
// number of threads at once.
#pragma once

#include <condition_variable>
#include <mutex>

namespace rangelib {

/// Readers hold a `Reading` for the length of a call; a change is prepared beside the structure
/// while they go on (changes one at a time), then published with `publish`, which waits for
/// the readers in flight and holds back new ones only for the swap. A waiting publish goes
/// before new readers, so that a steady stream of calls cannot starve it.
class ChangeGate {
 public:
  class Reading {
   public:
    explicit Reading(ChangeGate& gate) : gate_(gate) {
      std::unique_lock<std::mutex> lock(gate_.mutex_);
      gate_.turn_.wait(lock, [&] { return !gate_.publishing_; });
      ++gate_.readers_;
    }
    ~Reading() {
      std::lock_guard<std::mutex> lock(gate_.mutex_);
      if (--gate_.readers_ == 0) gate_.turn_.notify_all();
    }
    Reading(const Reading&) = delete;
    Reading& operator=(const Reading&) = delete;

   private:
    ChangeGate& gate_;
  };

  /// Held while a change is prepared and published: one change at a time.
  std::unique_lock<std::mutex> changing() { return std::unique_lock<std::mutex>(change_); }

  /// Runs swap() with no reader inside; the caller holds `changing()`.
  template <class Swap>
  void publish(Swap&& swap) {
    std::unique_lock<std::mutex> lock(mutex_);
    publishing_ = true;
    turn_.wait(lock, [&] { return readers_ == 0; });
    swap();
    publishing_ = false;
    turn_.notify_all();
  }

 private:
  std::mutex mutex_, change_;
  std::condition_variable turn_;
  int readers_ = 0;
  bool publishing_ = false;
};

}  // namespace rangelib
