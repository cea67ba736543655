// vdbslab (internal): the slab renderer's L3 cache, an on-disk database of slab images (issue 5;
// Li, Kaufman, Kreeger 2001, sec. 6: slab images pre-rendered for a set of view directions).
//
// One file per image, <root>/<digest>/<key>.slab (16 hex digits each). The digest covers
// everything an image depends on (slabImageDigest), so a changed asset, transfer function or
// option never serves a stale image: it reads another folder. Files are written atomically and
// checked on reading (size, magic, version, key, the expected projection bit for bit, a checksum
// of the pixels); an unusable file is a miss, counted, and the next write replaces it. A byte
// budget bounds the whole root: beyond it the least recently used files go, whichever input's
// folder holds them (files found at start are ordered by their modification time; a folder of
// another input left empty is removed), so changed inputs do not pile up folders forever.
#pragma once

#include "SlabImage.h"

#include <vdbslab/render/SlabRenderer.h>

#include <cstdint>
#include <deque>
#include <filesystem>
#include <list>
#include <memory>
#include <string>
#include <unordered_map>

namespace vdbslab::render_detail {

/// 64-bit digest of what a slab image depends on: the density grid (every stored value, tiles
/// and transform), the slab sets (they carry the lumen's topology), the transfer function, the
/// shading and the options that shape images (step, pixel spacing, margin, tolerance, direction
/// mode, termination, shading switch). Deterministic (OpenVDB iterates leaves in coordinate order).
std::uint64_t slabImageDigest(const openvdb::FloatGrid& density, const SlabSets& sets,
                              const TransferFunction& tf, const ShadingParameters& shading,
                              const SlabRenderOptions& options);

class SlabImageStore
{
public:
    /// Creates <root>/<digest>/ when missing (throws OutputError naming it when it cannot) and
    /// takes stock of the images already there and in the root's other digest folders;
    /// `budgetBytes` bounds their total size (the oldest go at once when they exceed it).
    /// `normals`: its images carry normal texels (deferred shading; the digest tells the kinds
    /// apart, so one folder holds one kind).
    SlabImageStore(const std::string& root, std::uint64_t digest,
                   std::uint64_t budgetBytes = ~std::uint64_t(0), bool normals = false);

    /// The stored image of `key` when it exists and passes every check against `expected` (its
    /// projection), else null (counted in `misses`, or in `rejected` for an unusable file).
    std::shared_ptr<const SlabImage> read(std::uint64_t key, const SlabProjection& expected);
    /// Stores `image` atomically, then removes least recently used files while the folder is over
    /// budget (an image larger than the whole budget is not stored). A failed write is counted
    /// in `writeErrors`, never thrown: the frame does not depend on it.
    void write(std::uint64_t key, const SlabImage& image);

    const std::string& folder() const { return mFolder; }
    std::uint64_t bytes() const { return mBytes; }           ///< of this input's images
    std::uint64_t otherBytes() const { return mOtherBytes; } ///< of other inputs' images it knows of
    std::uint64_t hits = 0, misses = 0, rejected = 0, writes = 0, writeErrors = 0, evictions = 0;

private:
    std::string path(std::uint64_t key) const;
    using Time = std::filesystem::file_time_type;
    /// Most recently used, with this size, last used at `time`.
    void touch(std::uint64_t key, std::uint64_t size, Time time = Time::clock::now());
    void forget(std::uint64_t key);
    void evictOverBudget(); ///< deletes least recently used files until within the budget

    struct Entry
    {
        std::list<std::uint64_t>::iterator order;
        std::uint64_t size;
        Time time;
    };
    struct OtherFile ///< an image of another input, found at start
    {
        Time time;
        std::string path;
        std::uint64_t size;
    };

    std::string mFolder;
    std::uint64_t mBudget, mBytes = 0, mOtherBytes = 0;
    bool mNormals = false;
    std::list<std::uint64_t> mOrder; ///< least recently used first
    std::unordered_map<std::uint64_t, Entry> mFiles;
    std::deque<OtherFile> mOthers; ///< oldest first
};

} // namespace vdbslab::render_detail
