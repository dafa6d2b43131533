// Cache-line aligned vectors for the per-grain and per-entry arrays: the
// 8-wide passes load and store 64 bytes at a time, and from a 64-byte
// aligned start each of those is one cache line instead of two (the 16-byte
// alignment of malloc made most of them split).
#pragma once
#include <cstddef>
#include <new>
#include <vector>

namespace saltation {

constexpr std::size_t kCacheLine = 64;  // bytes

template <class T>
struct CacheAligned {
    using value_type = T;
    CacheAligned() = default;
    template <class U>
    CacheAligned(const CacheAligned<U>&) noexcept {}
    T* allocate(std::size_t count) {
        return static_cast<T*>(::operator new(count * sizeof(T), std::align_val_t(kCacheLine)));
    }
    void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t(kCacheLine)); }
    template <class U>
    bool operator==(const CacheAligned<U>&) const noexcept {
        return true;
    }
    template <class U>
    bool operator!=(const CacheAligned<U>&) const noexcept {
        return false;
    }
};

template <class T>
using AlignedVector = std::vector<T, CacheAligned<T>>;

}  // namespace saltation
