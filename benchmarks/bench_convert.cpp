// Conversion benchmark (issue: foundation): CT volume file -> sparse asset on the phantom.
// Prints wall time per stage, peak RSS, asset bytes against dense int16 bytes, and active voxels
// against total. Usage: bench_convert [N=512] [workdir=/tmp] [seed=1]
#include <vdbslab/asset/Asset.h>
#include <vdbslab/io/VolumeIO.h>
#include <vdbslab/phantom/Phantom.h>
#include <vdbslab/segment/LumenSegmentation.h>

#include <openvdb/openvdb.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <sys/resource.h>
#include <thread>

using namespace vdbslab;
using Clock = std::chrono::steady_clock;

static double since(Clock::time_point t)
{
    return std::chrono::duration<double>(Clock::now() - t).count();
}

static double peakRssMiB()
{
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return double(u.ru_maxrss) / 1024.0;
}

int main(int argc, char** argv)
{
    openvdb::initialize();
    const int n = argc > 1 ? std::atoi(argv[1]) : 512;
    const std::string dir = argc > 2 ? argv[2] : "/tmp";
    const unsigned seed = argc > 3 ? unsigned(std::atoi(argv[3])) : 1u;
    const std::string nii = dir + "/bench_phantom_" + std::to_string(n) + ".nii.gz";
    const std::string vdb = dir + "/bench_phantom_" + std::to_string(n) + ".vdb";

    try {
        auto t = Clock::now();
        PhantomOptions po;
        po.dims = openvdb::Coord(n);
        po.seed = seed;
        if (!std::filesystem::exists(nii)) {
            writeVolume(makePhantom(po).volume, nii);
            std::printf("phantom %d^3 generated and written in %.2f s (not part of the conversion)\n", n,
                        since(t));
        }
        const double rssBefore = peakRssMiB();

        const auto t0 = Clock::now();
        t = t0;
        const CtVolume volume = readVolume(nii);
        const double tRead = since(t);
        t = Clock::now();
        const LumenSegmentation seg = segmentLumen(volume);
        const double tSeg = since(t);
        t = Clock::now();
        const Asset asset = buildAsset(volume, seg);
        const double tBuild = since(t);
        t = Clock::now();
        writeAsset(asset, vdb);
        const double tWrite = since(t);
        const double total = since(t0);

        const AssetStats st = computeStats(asset);
        const double fileBytes = double(std::filesystem::file_size(vdb));
        const double dense16 = double(st.totalVoxels) * 2.0;
        std::printf("convert %s (%d^3, %u hardware threads)\n", nii.c_str(), n,
                    std::thread::hardware_concurrency());
        std::printf(
            "  read %.2f s  segment %.2f s  build %.2f s  write %.2f s  total %.2f s   (goal <= 15 s)\n",
            tRead, tSeg, tBuild, tWrite, total);
        std::printf("  peak RSS %.0f MiB (%.0f MiB before the conversion)\n", peakRssMiB(), rssBefore);
        std::printf("  asset %.1f MiB on disk = %.2f %% of dense int16 (%.1f MiB)   (goal <= 10 %%)\n",
                    fileBytes / 1048576.0, 100.0 * fileBytes / dense16, dense16 / 1048576.0);
        std::printf("  density active %llu of %llu voxels (%.2f %%), lumen %llu (%.2f %%), segments %zu\n",
                    (unsigned long long)st.densityActiveVoxels, (unsigned long long)st.totalVoxels,
                    100.0 * double(st.densityActiveVoxels) / double(st.totalVoxels),
                    (unsigned long long)st.lumenVoxels,
                    100.0 * double(st.lumenVoxels) / double(st.totalVoxels), seg.kept.size());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_convert: %s\n", e.what());
        return 1;
    }
    return 0;
}
