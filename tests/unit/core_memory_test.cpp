// core/memory: after keep_freed_memory(), even blocks past glibc's highest mmap threshold come from the heap and
// stay there when freed, so a training step reuses them instead of faulting fresh pages in.
#include <catch2/catch.hpp>
#include <malloc.h>

#include <cstdlib>
#include <cstring>

#include "core/memory.h"

TEST_CASE("large blocks are served from the heap and kept after free", "[core][memory]") {
  REQUIRE(casrl::keep_freed_memory());
  REQUIRE(casrl::keep_freed_memory());  // idempotent
  constexpr std::size_t kBytes = 48U << 20;  // past the 32 MB threshold: glibc would mmap it
  const std::size_t mmapped_before = mallinfo2().hblkhd;
  void* p = std::malloc(kBytes);
  REQUIRE(p != nullptr);
  std::memset(p, 1, kBytes);
  CHECK(mallinfo2().hblkhd == mmapped_before);  // not an mmap'ed block
  const std::size_t heap_with = mallinfo2().arena;
  CHECK(heap_with >= kBytes);
  std::free(p);
  CHECK(mallinfo2().arena == heap_with);  // not trimmed: the next block of that size reuses these pages
  void* q = std::malloc(kBytes);
  CHECK(mallinfo2().arena == heap_with);
  std::free(q);
}
