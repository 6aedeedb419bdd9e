#include "core/buffer_pool.h"

#include <algorithm>
#include <mutex>
#include <vector>

namespace tb {

namespace {

struct Pooled {
  std::unique_ptr<std::byte[]> data;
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
    p.free.push_back({std::unique_ptr<std::byte[]>(data), capacity});
    return;
  }
  // Full: keep the larger buffers, which are the costly ones to fault in.
  auto smallest = std::min_element(p.free.begin(), p.free.end(),
                                   [](const Pooled& a, const Pooled& b) { return a.capacity < b.capacity; });
  if (smallest->capacity < capacity) {
    smallest->data.reset(data);
    smallest->capacity = capacity;
  } else {
    delete[] data;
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
    got.data.reset(new std::byte[want]);  // default-initialised: not zero-filled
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
