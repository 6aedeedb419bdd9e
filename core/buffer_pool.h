#pragma once
// Read buffers that are reused instead of freed. A file read into a fresh
// allocation pays a page fault per 4 KiB page the first time it is written;
// reading one sequence after another into recycled buffers does not. When the
// last shared_ptr to a pooled buffer goes, the buffer returns to the pool
// (at most kPooledBuffers of them; the rest are freed), so memory stays
// bounded by the buffers in use plus the pool.
//
//   std::shared_ptr<std::byte[]> b = pooled_buffer(bytes);   // not zero-filled
//   ... read into b.get() ...
//   b.reset();                                               // back to the pool

#include <cstddef>
#include <memory>

namespace tb {

inline constexpr std::size_t kPooledBuffers = 8;

// A buffer of at least `bytes` bytes (not zero-filled): the smallest pooled
// one that is large enough, else a new one. Thread-safe.
std::shared_ptr<std::byte[]> pooled_buffer(std::size_t bytes);

// Buffers waiting in the pool and their bytes (for tests and benchmarks).
struct PoolStats {
  std::size_t buffers = 0;
  std::size_t bytes = 0;
};
PoolStats buffer_pool_stats();

}  // namespace tb
