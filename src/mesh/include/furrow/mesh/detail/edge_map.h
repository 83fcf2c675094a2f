#pragma once
// A flat hash map from an edge key (two 32-bit vertex ids) to two 32-bit values (internal to the
// mesh and tracks modules): open addressing, linear probing, tombstones; much cheaper than
// std::unordered_map for the millions of edges of a stitched tile.

#include <array>
#include <cstdint>
#include <utility>
#include <vector>

namespace furrow::mesh::detail {

class EdgeMap {
 public:
  static constexpr std::uint32_t kNoValue = ~std::uint32_t{0};
  struct Entry {
    std::uint64_t first = kEmpty;
    std::array<std::uint32_t, 2> second{kNoValue, kNoValue};
  };
  explicit EdgeMap(std::size_t expect) {
    std::size_t cap = 16;
    while (cap < expect * 2) cap *= 2;
    slots_.assign(cap, {});
  }
  Entry* find(std::uint64_t key) {
    for (std::size_t i = hash(key);; i = (i + 1) & (slots_.size() - 1)) {
      if (slots_[i].first == key) return &slots_[i];
      if (slots_[i].first == kEmpty) return nullptr;
    }
  }
  std::pair<Entry*, bool> try_emplace(std::uint64_t key) {
    if ((used_ + 1) * 2 > slots_.size()) grow();
    std::size_t tomb = kNoSlot;
    for (std::size_t i = hash(key);; i = (i + 1) & (slots_.size() - 1)) {
      if (slots_[i].first == key) return {&slots_[i], false};
      if (slots_[i].first == kTomb && tomb == kNoSlot) tomb = i;
      if (slots_[i].first == kEmpty) {
        const std::size_t at = tomb != kNoSlot ? tomb : i;
        if (tomb == kNoSlot) ++used_;
        slots_[at] = {key, {kNoValue, kNoValue}};
        ++live_;
        return {&slots_[at], true};
      }
    }
  }
  void erase(Entry* e) {
    e->first = kTomb;
    --live_;
  }
  template <typename F>
  void for_each(F&& f) const {
    for (const Entry& e : slots_)
      if (e.first != kEmpty && e.first != kTomb) f(e);
  }
  std::size_t size() const { return live_; }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0}, kTomb = ~std::uint64_t{0} - 1;
  static constexpr std::size_t kNoSlot = ~std::size_t{0};
  std::size_t hash(std::uint64_t k) const { return static_cast<std::size_t>((k * 0x9E3779B97F4A7C15ull) >> 20) & (slots_.size() - 1); }
  // Rehash when live and dead slots fill half the table: at twice the size only while live ones
  // fill a quarter of it (a map whose keys are replaced again and again, as flips do, grew
  // without bound on its tombstones).
  void grow() {
    std::vector<Entry> old;
    old.swap(slots_);
    slots_.assign(live_ * 4 >= old.size() ? old.size() * 2 : old.size(), {});
    used_ = live_ = 0;
    for (const Entry& e : old)
      if (e.first != kEmpty && e.first != kTomb) *try_emplace(e.first).first = e;
  }
  std::vector<Entry> slots_;
  std::size_t used_ = 0, live_ = 0;
};


}  // namespace furrow::mesh::detail
