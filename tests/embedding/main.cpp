// Embedding vdbslab: a program that makes its own OpenVDB grid in code (no file, no conversion)
// and renders it in memory with vdbslab's exact reference ray caster. The grid is what a colon
// asset's density grid looks like (docs/asset-format.md): HU, a hollow tube of air (-1000 HU)
// inside a +40 HU tissue wall, 0.7 mm voxels, background 0 HU outside the wall.
//
// Prints one line and exits 0 when the 128x128 frame is non-empty and NaN-free, 1 otherwise.
// Built against the installed package by the CTest test `embedding_package` (docs/embedding.md).
#include <vdbslab/Version.h>
#include <vdbslab/render/Camera.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/util/Error.h>

#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <exception>

namespace {

constexpr double kVoxelMm = 0.7;
constexpr double kLumenRadiusMm = 8.0; // air inside
constexpr double kWallMm = 3.0;        // tissue around it
constexpr double kLengthMm = 60.0;     // along +z, from z = 0

/// The tube as a FloatGrid of HU in world millimetres (index (0, 0, 0) at the world origin).
openvdb::FloatGrid::Ptr makeTube()
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setTransform(openvdb::math::Transform::createLinearTransform(kVoxelMm));
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    const double outer = kLumenRadiusMm + kWallMm;
    const int r = int(std::ceil(outer / kVoxelMm)), n = int(std::ceil(kLengthMm / kVoxelMm));
    auto acc = grid->getAccessor();
    for (int k = 0; k <= n; ++k)
        for (int j = -r; j <= r; ++j)
            for (int i = -r; i <= r; ++i) {
                const double d = std::hypot(i * kVoxelMm, j * kVoxelMm);
                if (d <= kLumenRadiusMm)
                    acc.setValue(openvdb::Coord(i, j, k), -1000.0f);
                else if (d <= outer)
                    acc.setValue(openvdb::Coord(i, j, k), 40.0f);
            }
    return grid;
}

} // namespace

int main()
{
    try {
        openvdb::initialize();
        const openvdb::FloatGrid::Ptr tube = makeTube();

        const vdbslab::ReferenceRenderer renderer(tube, vdbslab::TransferFunction::preset("ctc"));
        // Inside the tube near its start, looking down its axis (+z), image up +y.
        vdbslab::Camera camera =
            vdbslab::Camera::lookAt(openvdb::Vec3d(0.0, 0.0, 5.0), openvdb::Vec3d(0.0, 0.0, kLengthMm),
                                    openvdb::Vec3d(0.0, 1.0, 0.0), 70.0, 128, 128);
        camera.validate();
        vdbslab::ReferenceRenderStats stats;
        const vdbslab::Image image = renderer.render(camera, {}, &stats);

        // ---- GL framebuffer render (CMake option EMBEDDING_WITH_GL): to be added -------------
        // The same view drawn by the slab renderer into an OpenGL framebuffer, read back and
        // checked like `image` below, goes here once the slab renderer has a GL output.

        int hit = 0;
        double alphaSum = 0.0;
        for (int y = 0; y < image.height; ++y)
            for (int x = 0; x < image.width; ++x) {
                const float a = image.pixel(x, y)[3];
                alphaSum += a;
                if (a > 0.5f) ++hit;
            }
        const int pixels = image.width * image.height;
        const bool nan = vdbslab::hasNaN(image);
        const bool ok = image.width == 128 && image.height == 128 && hit > 0 && !nan;
        std::printf("vdbslab %s embedding: %dx%d frame of a %llu-voxel tube, %d of %d pixels hit, mean "
                    "alpha %.3f, %llu samples, NaN %s: %s\n",
                    vdbslab::version(), image.width, image.height,
                    static_cast<unsigned long long>(tube->activeVoxelCount()), hit, pixels, alphaSum / pixels,
                    static_cast<unsigned long long>(stats.samples), nan ? "yes" : "no", ok ? "ok" : "FAILED");
        return ok ? 0 : 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbslab embedding: %s\n", e.what());
        return 1;
    }
}
