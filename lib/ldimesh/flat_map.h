// A flat hash map from 64-bit keys (the edge keys key / ukey of mesh.h, or face indices) for the
// mesh passes that edit edges one at a time (flips, splits, merges, path searches): open
// addressing with linear probing in one array, so a lookup touches one or two cache lines
// instead of a node list of std::unordered_map, and erasing shifts the following run back (no
// tombstones to skip). Iteration order depends on the hashes and capacity: callers that need an
// order sort the keys. The key with all bits set is reserved (no edge key or index has it).
#pragma once
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace hpv::ldi {

template <class T>
class FlatMap {
 public:
  explicit FlatMap(std::size_t expected = 0) { rehash(capacity_for(expected)); }

  std::size_t size() const { return size_; }

  T* find(std::uint64_t k) {
    std::size_t i = slot_of(k);
    return slots_[i].key == k ? &slots_[i].value : nullptr;
  }
  const T* find(std::uint64_t k) const { return const_cast<FlatMap*>(this)->find(k); }
  bool contains(std::uint64_t k) const { return find(k) != nullptr; }
  // A hint that k will be looked up soon: loops over many keys in sorted order would otherwise
  // wait for one cache miss per lookup (the hash scatters neighbouring keys).
  void prefetch(std::uint64_t k) const { __builtin_prefetch(&slots_[hash(k)]); }

  // The value of k, inserted as T{} if absent. The reference lives until the next insertion.
  T& operator[](std::uint64_t k) {
    std::size_t i = slot_of(k);
    if (slots_[i].key == k) return slots_[i].value;
    if (4 * (size_ + 1) > 3 * slots_.size()) {  // at most 3/4 full
      rehash(2 * slots_.size());
      i = slot_of(k);
    }
    slots_[i].key = k;
    slots_[i].value = T{};
    ++size_;
    return slots_[i].value;
  }

  // Removes k if present; later entries of its probe run move back to keep every run unbroken.
  bool erase(std::uint64_t k) {
    std::size_t i = slot_of(k);
    if (slots_[i].key != k) return false;
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t j = (i + 1) & mask; slots_[j].key != kEmpty; j = (j + 1) & mask) {
      // Entry j may fill the hole at i only if its home slot is not in (i, j] (cyclically).
      const std::size_t home = hash(slots_[j].key);
      if (((j - home) & mask) >= ((j - i) & mask)) {
        slots_[i] = slots_[j];
        i = j;
      }
    }
    slots_[i].key = kEmpty;
    --size_;
    return true;
  }

  // f(key, value) for every entry, in slot order.
  template <class F>
  void for_each(F&& f) const {
    for (const Slot& s : slots_)
      if (s.key != kEmpty) f(s.key, s.value);
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t(0);
  struct Slot {
    std::uint64_t key = kEmpty;
    T value{};
  };

  static std::size_t capacity_for(std::size_t n) {
    std::size_t c = 16;
    while (3 * c < 4 * n) c *= 2;
    return c;
  }
  // Fibonacci hashing: the top bits of key * 2^64 / phi spread consecutive vertex indices.
  std::size_t hash(std::uint64_t k) const { return std::size_t((k * 0x9E3779B97F4A7C15ull) >> shift_); }
  // The slot holding k, or the empty slot where it would go.
  std::size_t slot_of(std::uint64_t k) const {
    const std::size_t mask = slots_.size() - 1;
    std::size_t i = hash(k);
    while (slots_[i].key != k && slots_[i].key != kEmpty) i = (i + 1) & mask;
    return i;
  }
  void rehash(std::size_t capacity) {
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(capacity, Slot{});
    shift_ = 64;
    for (std::size_t c = capacity; c > 1; c >>= 1) --shift_;
    for (const Slot& s : old)
      if (s.key != kEmpty) slots_[slot_of(s.key)] = s;
  }

  std::vector<Slot> slots_;
  std::size_t size_ = 0;
  int shift_ = 64;
};

}  // namespace hpv::ldi
