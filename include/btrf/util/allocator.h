#pragma once
// The process's malloc tuned for relocalization. By default glibc moves its mmap threshold up to the largest
// block freed so far and gives the top of a heap back to the system as soon as more than twice that is free
// there. OpenCV's SIFT allocates and frees tens of megabytes of image pyramid per frame (in its TBB worker
// threads), so every frame faulted those pages in again: the RGB-only pipeline's SIFT took 181 ms instead of
// 46 ms per redkitchen frame (scripts/benchmark_allocator.sh). A fixed mmap threshold of 32 MB and a trim
// threshold of 256 MB keep the pyramid's pages mapped from one frame to the next (at most 256 MB of freed memory
// stays with the process).
// Called at the start of every tool's main, the node's main and the nodelet's onInit (docs/results.md, "The allocator").
#include <cstdlib>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace btrf {

// Idempotent. Does nothing outside glibc, when BTRF_DEFAULT_MALLOC is set (glibc's defaults: for comparisons),
// or when the user set MALLOC_MMAP_THRESHOLD_ or MALLOC_TRIM_THRESHOLD_ (glibc reads them itself).
inline void configureAllocator() {
#if defined(__GLIBC__) && defined(M_MMAP_THRESHOLD) && defined(M_TRIM_THRESHOLD)
  if (std::getenv("BTRF_DEFAULT_MALLOC") || std::getenv("MALLOC_MMAP_THRESHOLD_") ||
      std::getenv("MALLOC_TRIM_THRESHOLD_"))
    return;
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
}

}  // namespace btrf
