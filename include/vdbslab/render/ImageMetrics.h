// vdbslab: image error measures, the accuracy half of every speed figure (issues 5 and 6).
// Images are compared as displayed: premultiplied RGB over black (alpha is not compared).
#pragma once

#include <vdbslab/render/Image.h>

namespace vdbslab {

struct ImageError
{
    double psnrDb = 0.0;       ///< 10 log10(1 / MSE) over R, G, B; +inf for identical images
    double ssim = 1.0;         ///< mean SSIM of the luma (Wang et al. 2004, 8x8 windows, stride 4)
    double maxAbs = 0.0;       ///< largest |difference| of any R, G, B value
    double fractionOff4 = 0.0; ///< pixels with some channel off by more than 4/255
};

/// Throws Error when the sizes differ or either image has NaN.
ImageError compareImages(const Image& test, const Image& reference);

/// Mean |a - b| over the R, G, B values of all pixels: the frame-to-frame change of a fly-through
/// (issue 6, temporal stability). Throws Error when the sizes differ.
double meanAbsDifference(const Image& a, const Image& b);

} // namespace vdbslab
