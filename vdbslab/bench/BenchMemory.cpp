// The bench's memory plan (BenchMemory.h).
#include "bench/BenchMemory.h"

#include <cstring>
#include <exception>
#include <fstream>
#include <string>

namespace vdbslab::bench_detail {

std::uint64_t procBytes(const char* file, const char* key)
{
    std::ifstream f(file);
    const std::size_t n = std::strlen(key);
    for (std::string line; std::getline(f, line);)
        if (line.compare(0, n, key) == 0) try {
                return std::stoull(line.substr(n)) * 1024; // kB
            } catch (const std::exception&) {
                return 0; // not a number: as if absent
            }
    return 0;
}

std::uint64_t cacheBoundBytes(const SlabRenderOptions& o)
{
    if (o.cache == CacheMode::None) return 0;
    std::uint64_t n = o.hostCacheBytes;
    if (o.cache == CacheMode::HostAndTexture)
        n += std::uint64_t(o.textureCacheBytes) * (o.compositor == CompositorKind::Cpu ? 1 : 2);
    return n;
}

std::vector<std::vector<std::size_t>> packPasses(const std::vector<std::uint64_t>& bounds,
                                                 std::uint64_t budget,
                                                 const std::vector<std::uint64_t>& frameBytes,
                                                 std::uint64_t frameBudget)
{
    std::vector<std::vector<std::size_t>> passes;
    std::uint64_t used = 0, framesUsed = 0;
    for (std::size_t i = 0; i < bounds.size(); ++i) {
        const std::uint64_t frames = i < frameBytes.size() ? frameBytes[i] : 0;
        const bool fits = budget == 0 || used + bounds[i] <= budget || bounds[i] == 0;
        const bool framesFit = frameBudget == 0 || framesUsed + frames <= frameBudget;
        if (passes.empty() || (!fits && !passes.back().empty() && used > 0) ||
            (!framesFit && !passes.back().empty() && framesUsed > 0)) {
            passes.emplace_back();
            used = 0, framesUsed = 0;
        }
        passes.back().push_back(i);
        used += bounds[i], framesUsed += frames;
    }
    return passes;
}

} // namespace vdbslab::bench_detail
