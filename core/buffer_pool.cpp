#include "core/buffer_pool.h"

#include <sys/mman.h>

#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <new>
#include <vector>

namespace tb {

namespace {

// Large buffers are 2 MiB-aligned and asked for transparent huge pages: a
// 56 MB buffer then costs 28 page faults instead of 14000 the first time.
constexpr std::size_t kHuge = std::size_t{2} << 20;

std::byte* allocate(std::size_t capacity) {
  void* p = nullptr;
  if (capacity >= 2 * kHuge) {
    p = std::aligned_alloc(kHuge, (capacity + kHuge - 1) / kHuge * kHuge);
    if (p != nullptr) ::madvise(p, capacity, MADV_HUGEPAGE);
  } else {
    p = std::malloc(capacity);
  }
  if (p == nullptr) throw std::bad_alloc();
  return static_cast<std::byte*>(p);
}

struct Free {
  void operator()(std::byte* p) const { std::free(p); }
};

struct Pooled {
  std::unique_ptr<std::byte, Free> data;
  std::size_t capacity = 0;
};

struct Pool {
  std::mutex mutex;
  std::vector<Pooled> free;
};

Pool& pool() {
  static Pool* p = new Pool();  // never destroyed: buffers may return during static destruction
  return *p;
}

void give_back(std::byte* data, std::size_t capacity) {
  Pool& p = pool();
  std::lock_guard<std::mutex> g(p.mutex);
  if (p.free.size() < kPooledBuffers) {
    p.free.push_back({std::unique_ptr<std::byte, Free>(data), capacity});
    return;
  }
  // Full: keep the larger buffers, which are the costly ones to fault in.
  auto smallest = std::min_element(p.free.begin(), p.free.end(),
                                   [](const Pooled& a, const Pooled& b) { return a.capacity < b.capacity; });
  if (smallest->capacity < capacity) {
    smallest->data.reset(data);
    smallest->capacity = capacity;
  } else {
    std::free(data);
  }
}

}  // namespace

std::shared_ptr<std::byte[]> pooled_buffer(std::size_t bytes) {
  const std::size_t want = std::max<std::size_t>(bytes, 1);
  Pooled got;
  {
    Pool& p = pool();
    std::lock_guard<std::mutex> g(p.mutex);
    auto best = p.free.end();
    for (auto it = p.free.begin(); it != p.free.end(); ++it)
      if (it->capacity >= want && (best == p.free.end() || it->capacity < best->capacity)) best = it;
    if (best != p.free.end()) {
      got = std::move(*best);
      p.free.erase(best);
    }
  }
  if (!got.data) {
    got.capacity = want;
    got.data.reset(allocate(want));  // not zero-filled
  }
  const std::size_t capacity = got.capacity;
  std::byte* raw = got.data.release();
  return std::shared_ptr<std::byte[]>(raw, [capacity](std::byte* d) { give_back(d, capacity); });
}

PoolStats buffer_pool_stats() {
  Pool& p = pool();
  std::lock_guard<std::mutex> g(p.mutex);
  PoolStats s;
  s.buffers = p.free.size();
  for (const auto& b : p.free) s.bytes += b.capacity;
  return s;
}

}  // namespace tb
