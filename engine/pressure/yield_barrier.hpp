// engine/pressure/yield_barrier.hpp: a barrier for the threads of one OpenMP region that
// waits by yielding the core (sched_yield) instead of spinning or sleeping (engine layer).
//
// The iterative solvers pass a few barriers per iteration, some 200 a step. libgomp's own
// barrier either spins (fast alone, but beside another busy process the spinning threads
// take the cores the working ones need: a run 5-50x slower) or, under the passive wait
// policy the programs set (jobs/thread_policy.hpp), sleeps in the kernel (about 10 us a
// barrier on this machine, 30 % of a step). Yielding costs about a microsecond when the
// core has nothing else to run and hands the core over when it has (docs/performance.md,
// "Shared cores").
#pragma once

#include <sched.h>

#include <atomic>

namespace mps {

class YieldBarrier {
public:
    explicit YieldBarrier(int threads) : threads_(threads) {}
    // Every one of the region's threads calls it; returns once all have. Release/acquire:
    // what a thread wrote before it is visible to all after it.
    void wait() {
        if (threads_ <= 1) return;
        const unsigned gen = generation_.load(std::memory_order_acquire);
        if (arrived_.fetch_add(1, std::memory_order_acq_rel) == threads_ - 1) {
            arrived_.store(0, std::memory_order_relaxed);
            generation_.fetch_add(1, std::memory_order_acq_rel);
            return;
        }
        while (generation_.load(std::memory_order_acquire) == gen) sched_yield();
    }

private:
    const int threads_;
    std::atomic<int> arrived_{0};
    std::atomic<unsigned> generation_{0};
};

}  // namespace mps
