#include "core/memory.h"

#include <malloc.h>

namespace casrl {

bool keep_freed_memory() {
  constexpr int kMmapThresholdBytes = 32 << 20;  // glibc's maximum on 64-bit (HEAP_MAX_SIZE / 2)
  constexpr int kTrimThresholdBytes = 1 << 30;
  const bool mmap_ok = ::mallopt(M_MMAP_THRESHOLD, kMmapThresholdBytes) == 1;
  const bool trim_ok = ::mallopt(M_TRIM_THRESHOLD, kTrimThresholdBytes) == 1;
  // Blocks past even that threshold (the paper widths' caches, tens of MB per layer) would still be mmap'ed and
  // munmap'ed per minibatch: no mmap at all, so that they are reused from the heap too.
  const bool no_mmap_ok = ::mallopt(M_MMAP_MAX, 0) == 1;
  return mmap_ok && trim_ok && no_mmap_ok;
}

}  // namespace casrl
