#pragma once
// Process-wide allocator settings for casrl's compute loops.
namespace casrl {

// Training allocates and frees the same large Eigen temporaries and GEMM blocks in every minibatch. With glibc's
// defaults, blocks past the (dynamic) mmap threshold are munmap'ed on free and the heap top is trimmed, so each
// update page-faults tens of MB back in (perf: ~12 % of a PPO step in the kernel's fault path). This keeps freed
// memory in the process (resident size stays at its peak): a high mmap threshold, no trimming, and no mmap for
// any block, since at the paper widths single caches pass even the highest threshold glibc accepts (32 MB; without
// this a two-thread paper-preset PPO step ran 1.37x slower, docs/benchmarks.md, session 12). Called once by run_cli
// (every casrl main) and by the benchmarks; idempotent. Returns false when glibc refused a setting.
bool keep_freed_memory();

}  // namespace casrl
