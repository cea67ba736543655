// The Fig. 5-like picture: the lumen tinted on its slice, slab boxes outlined, portals drawn on
// their planes; a slice outside the lumen is an error rather than a picture of nothing.
#include "SlabShapes.h"

#include <vdbslab/render/Image.h>
#include <vdbslab/slab/SlabFigure.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

using namespace vdbslab;

namespace {

/// Pixels whose colour is (r, g, b) within 1e-3.
int count(const Image& img, float r, float g, float b)
{
    int n = 0;
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            const float* p = img.pixel(x, y);
            n += std::abs(p[0] - r) < 1e-3f && std::abs(p[1] - g) < 1e-3f && std::abs(p[2] - b) < 1e-3f;
        }
    return n;
}

} // namespace

TEST(SlabFigure, LumenBoxesAndPortalsOnTheSlice)
{
    // A tube along z, cut every 8 voxels: the z set's layers meet at portals across the tube.
    const test::Shape tube = test::straightTube(2, 60.0, 5.0);
    SlabOptions so;
    so.thickness = 8;
    const SlabSet set = buildSlabSet(*tube.lumen, 2, so);
    ASSERT_GE(set.portals.size(), 3u);
    SlabFigureOptions fo;
    fo.pixelsPerVoxel = 2;
    const Image img = drawSlabFigure(set, *tube.lumen, nullptr, fo);
    const openvdb::CoordBBox bb = tube.lumen->evalActiveVoxelBoundingBox();
    EXPECT_EQ(img.width, (bb.dim().x() + 8) * 2);  // u = x, with a 4-voxel margin each side
    EXPECT_EQ(img.height, (bb.dim().z() + 8) * 2); // w = z
    EXPECT_TRUE(isValidFrame(img));
    EXPECT_GT(count(img, 0.25f, 0.35f, 0.8f), 0) << "the lumen, tinted (no density: black otherwise)";
    EXPECT_GT(count(img, 0.1f, 0.9f, 0.2f), 0) << "slab boxes outlined";
    EXPECT_GT(count(img, 1.0f, 0.15f, 0.1f), 0) << "portals";
    // Outside the lumen's range along v (y here): an error naming the range, not an empty picture.
    for (const int slice : {bb.min().y() - 1, bb.max().y() + 1}) {
        fo.slice = slice;
        EXPECT_THROW(drawSlabFigure(set, *tube.lumen, nullptr, fo), InputError) << slice;
    }
    fo.slice = bb.max().y();
    EXPECT_NO_THROW(drawSlabFigure(set, *tube.lumen, nullptr, fo));
}
