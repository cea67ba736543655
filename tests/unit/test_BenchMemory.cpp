// The bench's memory plan: cache bounds per row and their packing into passes along the path.
#include "bench/BenchMemory.h"

#include <gtest/gtest.h>

#include <fstream>

using namespace vdbslab;
using namespace vdbslab::bench_detail;

TEST(BenchMemory, PassesKeepTheRowOrderAndTheBudget)
{
    using Passes = std::vector<std::vector<std::size_t>>;
    const std::vector<std::uint64_t> bounds{0, 5, 5, 12, 0, 3};
    EXPECT_EQ(packPasses(bounds, 0), Passes({{0, 1, 2, 3, 4, 5}}));      // no limit
    EXPECT_EQ(packPasses(bounds, 10), Passes({{0, 1, 2}, {3, 4}, {5}})); // 12 alone, 0 joins it
    EXPECT_EQ(packPasses(bounds, 1), Passes({{0, 1}, {2}, {3, 4}, {5}}));
    EXPECT_EQ(packPasses(bounds, 100), Passes({{0, 1, 2, 3, 4, 5}}));
    EXPECT_EQ(packPasses({}, 10), Passes{});
    EXPECT_EQ(packPasses({0, 0}, 1), Passes({{0, 1}})); // reference rows hold no caches
}

TEST(BenchMemory, PassesKeepTheRowsFramesWithinTheirBudget)
{
    using Passes = std::vector<std::vector<std::size_t>>;
    const std::vector<std::uint64_t> bounds{0, 5, 5, 12, 0, 3};
    const std::vector<std::uint64_t> frames{4, 8, 8, 8, 4, 8};
    EXPECT_EQ(packPasses(bounds, 0, frames, 0), Passes({{0, 1, 2, 3, 4, 5}}));
    EXPECT_EQ(packPasses(bounds, 0, frames, 40), Passes({{0, 1, 2, 3, 4, 5}})); // 40 exactly
    EXPECT_EQ(packPasses(bounds, 0, frames, 20), Passes({{0, 1, 2}, {3, 4, 5}}));
    EXPECT_EQ(packPasses(bounds, 0, frames, 8), Passes({{0}, {1}, {2}, {3}, {4}, {5}}));
    EXPECT_EQ(packPasses(bounds, 0, frames, 1), Passes({{0}, {1}, {2}, {3}, {4}, {5}})); // each alone
    // Both budgets: a pass splits where either would be exceeded.
    EXPECT_EQ(packPasses(bounds, 10, frames, 16), Passes({{0, 1}, {2}, {3, 4}, {5}}));
    EXPECT_EQ(packPasses({0, 0}, 1, {4, 4}, 4), Passes({{0}, {1}})); // reference rows' frames count
}

TEST(BenchMemory, CacheBoundsFollowTheCacheMode)
{
    SlabRenderOptions o;
    o.hostCacheBytes = 100, o.textureCacheBytes = 10;
    o.cache = CacheMode::None;
    EXPECT_EQ(cacheBoundBytes(o), 0u);
    o.cache = CacheMode::Host;
    EXPECT_EQ(cacheBoundBytes(o), 100u);
    o.cache = CacheMode::HostAndTexture;
    o.compositor = CompositorKind::Cpu;
    EXPECT_EQ(cacheBoundBytes(o), 110u); // the mesh cache
    o.compositor = CompositorKind::Auto;
    EXPECT_EQ(cacheBoundBytes(o), 120u); // and the GL textures, where GL is picked
}

TEST(BenchMemory, ProcFilesReadInBytes)
{
    const std::string path = ::testing::TempDir() + "bench_memory_status";
    std::ofstream(path) << "Name:\ttest\nVmRSS:\t    2048 kB\nVmHWM:\t 4096 kB\n";
    EXPECT_EQ(procBytes(path.c_str(), "VmRSS:"), 2048u * 1024u);
    EXPECT_EQ(procBytes(path.c_str(), "VmHWM:"), 4096u * 1024u);
    EXPECT_EQ(procBytes(path.c_str(), "MemAvailable:"), 0u);
    EXPECT_EQ(procBytes("/nonexistent/status", "VmRSS:"), 0u);
}
