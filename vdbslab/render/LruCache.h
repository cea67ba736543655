// vdbslab (internal): a least-recently-used cache with a byte budget, the slab renderer's L2 (slab
// images in host memory) and L1 (warp-ready meshes; GL textures live in GlCompositor). Values are
// shared and immutable, so an entry evicted while a frame still draws it stays alive until then.
#pragma once

#include <cstddef>
#include <cstdint>
#include <list>
#include <memory>
#include <unordered_map>

namespace vdbslab::render_detail {

template <class Value> class LruCache
{
public:
    explicit LruCache(std::size_t budgetBytes = 0) : mBudget(budgetBytes) {}

    /// The value for `key` (now the most recently used), or null.
    std::shared_ptr<const Value> find(std::uint64_t key)
    {
        const auto it = mMap.find(key);
        if (it == mMap.end()) {
            ++misses;
            return nullptr;
        }
        ++hits;
        mList.splice(mList.begin(), mList, it->second);
        return it->second->value;
    }

    /// Inserts (or replaces) and evicts least recently used entries beyond the budget. An entry
    /// larger than the whole budget is not kept.
    void insert(std::uint64_t key, std::shared_ptr<const Value> value, std::size_t bytes)
    {
        erase(key);
        if (bytes > mBudget) return;
        mList.push_front({key, std::move(value), bytes});
        mMap[key] = mList.begin();
        mBytes += bytes;
        while (mBytes > mBudget && !mList.empty()) {
            mBytes -= mList.back().bytes;
            mMap.erase(mList.back().key);
            mList.pop_back();
            ++evictions;
        }
    }

    /// Whether `key` is held (no effect on the order or the counts).
    bool contains(std::uint64_t key) const { return mMap.count(key) != 0; }

    void erase(std::uint64_t key)
    {
        const auto it = mMap.find(key);
        if (it == mMap.end()) return;
        mBytes -= it->second->bytes;
        mList.erase(it->second);
        mMap.erase(it);
    }

    void clear()
    {
        mList.clear();
        mMap.clear();
        mBytes = 0;
    }

    std::size_t bytes() const { return mBytes; }
    std::size_t size() const { return mMap.size(); }
    std::size_t budget() const { return mBudget; }

    std::uint64_t hits = 0, misses = 0, evictions = 0;

private:
    struct Entry
    {
        std::uint64_t key;
        std::shared_ptr<const Value> value;
        std::size_t bytes;
    };
    std::size_t mBudget;
    std::size_t mBytes = 0;
    std::list<Entry> mList;
    std::unordered_map<std::uint64_t, typename std::list<Entry>::iterator> mMap;
};

} // namespace vdbslab::render_detail
