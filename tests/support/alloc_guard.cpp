// Replacement operator new/delete (every form: plain, array, nothrow, aligned, sized)
// that count allocations per thread before handing them to malloc (see alloc_guard.hpp).
#include "tests/support/alloc_guard.hpp"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

namespace {

// Trivially initialised thread_local: no constructor runs, so counting itself never
// allocates (the executable's static TLS block holds them).
thread_local uint64_t t_count = 0;
thread_local uint64_t t_bytes = 0;
thread_local bool t_abort = false;
std::atomic<uint64_t> g_count{0};

void note(std::size_t size) {
  ++t_count;
  t_bytes += size;
  g_count.fetch_add(1, std::memory_order_relaxed);
  if (t_abort) {
    t_abort = false;
    std::fprintf(stderr, "alloc_guard: allocation of %zu bytes while armed\n", size);
    std::abort();
  }
}

void* allocate(std::size_t size) {
  note(size);
  return std::malloc(size == 0 ? 1 : size);
}

void* allocate_aligned(std::size_t size, std::align_val_t align) {
  note(size);
  void* p = nullptr;
  const auto alignment = std::max(static_cast<std::size_t>(align), sizeof(void*));
  if (posix_memalign(&p, alignment, size == 0 ? 1 : size) != 0) return nullptr;
  return p;
}

void* allocate_or_throw(std::size_t size) {
  void* p = allocate(size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

void* allocate_aligned_or_throw(std::size_t size, std::align_val_t align) {
  void* p = allocate_aligned(size, align);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

}  // namespace

namespace scooter::test {

uint64_t AllocCounter::thread_count() {
  return t_count;
}
uint64_t AllocCounter::thread_bytes() {
  return t_bytes;
}
uint64_t AllocCounter::total_count() {
  return g_count.load(std::memory_order_relaxed);
}
void AllocCounter::set_abort_on_allocation(bool armed) {
  t_abort = armed;
}

}  // namespace scooter::test

// NOLINTBEGIN(misc-new-delete-overloads)
void* operator new(std::size_t size) {
  return allocate_or_throw(size);
}
void* operator new[](std::size_t size) {
  return allocate_or_throw(size);
}
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  return allocate(size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return allocate(size);
}
void* operator new(std::size_t size, std::align_val_t align) {
  return allocate_aligned_or_throw(size, align);
}
void* operator new[](std::size_t size, std::align_val_t align) {
  return allocate_aligned_or_throw(size, align);
}
void* operator new(std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  return allocate_aligned(size, align);
}
void* operator new[](std::size_t size, std::align_val_t align, const std::nothrow_t&) noexcept {
  return allocate_aligned(size, align);
}

void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  std::free(p);
}
// NOLINTEND(misc-new-delete-overloads)
