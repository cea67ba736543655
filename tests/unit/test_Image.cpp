// Image invariants: isValidFrame is the check every renderer's output passes (render/FrameCheck.h
// runs it on every frame in debug and sanitizer builds), so it must reject each way a frame can
// be broken and accept what the renderers legitimately produce.
#include <vdbslab/render/Image.h>
#include <vdbslab/util/Error.h>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

using namespace vdbslab;

TEST(Image, ValidFrameAcceptsEmptyAndOpaqueAndNoHit)
{
    Image image(3, 2);
    EXPECT_TRUE(isValidFrame(image)); // transparent, no hit (depth +inf)
    float* p = image.pixel(1, 1);
    p[0] = 0.2f, p[1] = 0.5f, p[2] = 1.0f, p[3] = 1.0f;
    image.depth[image.index(1, 1)] = 12.5f;
    EXPECT_TRUE(isValidFrame(image));
    EXPECT_TRUE(isValidFrame(Image()));
}

TEST(Image, ValidFrameRejectsNaNInfRangeAndPremultiplication)
{
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    auto broken = [](int channel, float value) {
        Image image(2, 2);
        image.pixel(1, 0)[channel] = value;
        if (channel != 3) image.pixel(1, 0)[3] = 1.0f;
        return image;
    };
    for (int c = 0; c < 4; ++c) {
        EXPECT_FALSE(isValidFrame(broken(c, nan))) << c;
        EXPECT_FALSE(isValidFrame(broken(c, inf))) << c;
        EXPECT_FALSE(isValidFrame(broken(c, -0.01f))) << c;
    }
    EXPECT_FALSE(isValidFrame(broken(3, 1.01f)));
    Image over(1, 1);
    over.rgba = {0.5f, 0.1f, 0.1f, 0.25f}; // colour above alpha: not premultiplied
    EXPECT_FALSE(isValidFrame(over));
    Image depth(1, 1);
    depth.depth[0] = nan;
    EXPECT_FALSE(isValidFrame(depth));
    depth.depth[0] = -1.0f;
    EXPECT_FALSE(isValidFrame(depth));
}

TEST(Image, BuffersThatDoNotFitTheSizeAreRefused)
{
    // An Image filled by hand: buffers of another size would be read or written out of bounds.
    Image good(4, 3);
    EXPECT_NO_THROW(checkImageBuffers(good, "good"));
    std::vector<Image> bad(4, good);
    bad[0].rgba.pop_back();
    bad[1].depth.resize(5);
    bad[2].normal.resize(7);
    bad[3].width = 5;
    for (const Image& b : bad) {
        EXPECT_THROW(checkImageBuffers(b, "bad"), Error);
        EXPECT_FALSE(isValidFrame(b));
        EXPECT_THROW(maxRgbaDifference(b, b), Error);
        EXPECT_THROW(meanRgbaDifference(good, b), Error);
        EXPECT_THROW(sideBySide({good, b}), Error);
        EXPECT_THROW(writeImage(b, "never-written.exr"), Error);
        EXPECT_THROW(writeDepth(b, "never-written.png"), Error);
    }
    good.normal.assign(3 * 12, 0.0f);
    EXPECT_NO_THROW(checkImageBuffers(good, "with normals"));
}
