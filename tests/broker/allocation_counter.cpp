// operator new replaced for test_broker: counts the allocations made on one thread (test_broker_commands.cpp
// sets it to the broker's thread around a stretch of forwarding). In its own file: GCC's mismatched-new-delete
// check misreads a replaced operator inlined beside the standard containers. Every form that a delete
// below frees is replaced, the nothrow and array ones too: libzmq allocates with new (std::nothrow), and
// AddressSanitizer aborts when its own new meets this file's free (alloc-dealloc-mismatch).
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <thread>

namespace jetswarm::test {
std::atomic<std::thread::id> counted_thread{};
std::atomic<std::uint64_t> counted_allocations{0};
}  // namespace jetswarm::test

void* operator new(std::size_t size) {
  if (jetswarm::test::counted_thread.load(std::memory_order_relaxed) == std::this_thread::get_id())
    jetswarm::test::counted_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return operator new(size);
  } catch (const std::bad_alloc&) {
    return nullptr;
  }
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept { return operator new(size, tag); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
