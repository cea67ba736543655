// vdbslab: the exact reference ray caster (issue 4). Every speed figure of the project is
// reported against the error of an image rendered by this class; its model (below, and precisely
// in docs/reference-renderer.md) is the definition of "exact" for the whole project.
//
// Emission-absorption ray casting of the asset's `density` grid (HU) with front-to-back
// compositing (Levoy 1988; Engel et al., Real-Time Volume Graphics, ch. 1 and 7):
//   * samples every `stepVoxels` (default 0.5 voxel, as in Li et al. §7) of the smallest voxel
//     spacing, on a lattice fixed per ray: depth t_k = tNear + k * step (world millimetres),
//     index position p_k = a + k * s with a = o + tNear * d, s = step * d (o, d: the index-space
//     image of the world ray, so anisotropic and rotated spacing is handled exactly);
//   * trilinear interpolation of the density in index space (voxel centres at integers);
//   * transfer function HU -> RGBA, opacity corrected for the sample distance;
//   * Phong shading with a headlight; the normal is the trilinear interpolation, at the sample,
//     of per-voxel central-difference gradients g_a(v) = (f(v + e_a) - f(v - e_a)) / 2 in index
//     space (as VTK's ray casters do), mapped to world space by the inverse-transpose of the
//     index->world matrix;
//   * early ray termination once accumulated alpha >= terminationAlpha (default 0.99);
//   * exact empty-space skipping (SkipStructure): leaps over transparent 8^3 blocks by a
//     Chebyshev distance map (proximity clouds) and, inside occupied blocks, one occupancy bit
//     per trilinear cell; packets of 8x8 rays first cross the air together as one beam
//     (Reshetov et al. 2005). Skipped samples are exactly ones whose classification is zero, so
//     skipping and exhaustive images are identical bit for bit (not merely within 1/255).
// Rays are clipped to the data bounds: the box, one voxel beyond every leaf and non-background
// tile, outside which the field is the constant background; the medium outside is not integrated.
#pragma once

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/util/Interrupt.h>

#include <openvdb/openvdb.h>

#include <cstdint>
#include <memory>
#include <mutex>

namespace vdbslab {

struct ReferenceRenderOptions
{
    double stepVoxels = 0.5; ///< sample distance in units of the smallest voxel spacing
    bool exhaustive = false; ///< every sample, from the tree only (to prove skipping exact)
    /// With skipping: each 8 x 8 packet of rays first leaps through the air as one beam
    /// (Reshetov et al. 2005) and its rays start where the beam stops; the same image and
    /// samples, fewer leaps. Off only to measure or test it.
    bool beamSkipping = true;
    bool shading = true; ///< Phong headlight; off = pure emission-absorption
    /// Also fill Image::normal: per pixel the opacity-weighted sum of the unit world-space normals
    /// of its non-transparent samples, sum of w_k N_k / |N_k| (samples with a vanishing gradient
    /// add nothing). With shading off it is what a compositor needs to shade the pixel later for
    /// another view direction (the slab renderer's deferred shading). Changes no other output.
    bool normals = false;
    bool threaded = true;
    /// Run the march built for AVX2 where the library has it and the CPU supports it
    /// (ReferenceRenderer::marchInstructionSet()); false: the baseline build. The same bits either
    /// way; off only to test or measure that.
    bool cpuDispatch = true;
    int tileSize = 32;              ///< square tiles of pixels, one TBB task each
    float terminationAlpha = 0.99f; ///< early ray termination threshold (1 = never)
    /// render(): one ray per pixelPitch x pixelPitch pixels of the same image plane, upsampled
    /// bilinearly (1..16; 1: every pixel, the exact image). A preview speed for the price of
    /// detail finer than the coarse grid (docs/bench-report.md measures the error). renderRays
    /// ignores it.
    int pixelPitch = 1;
    /// With pixelPitch > 1: adaptive refinement (Levoy 1990). The pitch halves level by level
    /// down to 1, casting rays only where the coarser grid bends by more than this (a second
    /// difference of some premultiplied RGBA channel, 0..1) or its rays disagree on hitting
    /// anything: silhouettes and fold edges get the exact image, smooth wall keeps the
    /// interpolation. 0: none. docs/reference-renderer.md measures it.
    float refineThreshold = 0.0f;
    Interrupter* interrupter = nullptr;

    /// Throws Error naming the first option out of its range (NaN included); render() and
    /// renderRays() call it, and so may a caller that keeps options to render with later.
    void validate() const;
};

struct ReferenceRenderStats
{
    std::uint64_t rays = 0;
    std::uint64_t samples = 0;        ///< density samples classified (excluding gradients)
    std::uint64_t shadedSamples = 0;  ///< samples with non-zero opacity
    std::uint64_t terminatedRays = 0; ///< rays stopped by early termination
    std::uint64_t leaps = 0;          ///< proximity-cloud leaps over transparent blocks
    std::uint64_t cellTests = 0;      ///< lattice positions tested against occupancy bits

    /// Sums another pass's or tile's counts (one place to extend with a new counter).
    ReferenceRenderStats& operator+=(const ReferenceRenderStats& s)
    {
        rays += s.rays, samples += s.samples, shadedSamples += s.shadedSamples;
        terminatedRays += s.terminatedRays, leaps += s.leaps, cellTests += s.cellTests;
        return *this;
    }
};

/// Phong coefficients of the headlight (the usual endoluminal look).
struct ShadingParameters
{
    float ambient = 0.25f;
    float diffuse = 0.75f;
    float specular = 0.25f;
    float shininess = 24.0f;
};

class ReferenceRenderer
{
public:
    /// `density` must have a linear (affine) transform; throws Error otherwise.
    ReferenceRenderer(openvdb::FloatGrid::ConstPtr density, TransferFunction transferFunction,
                      ShadingParameters shading = {});
    ~ReferenceRenderer();
    ReferenceRenderer(const ReferenceRenderer&) = delete;
    ReferenceRenderer& operator=(const ReferenceRenderer&) = delete;

    /// Renders one frame. Deterministic: the same bits for any thread count and tile order. May be
    /// called from several threads at once on one renderer (tests/unit/test_Concurrency.cpp).
    Image render(const Camera& camera, const ReferenceRenderOptions& options = {},
                 ReferenceRenderStats* stats = nullptr) const;
    /// render() into `frame`, the same bits, reusing its buffers where its size is the camera's
    /// (a viewer's frame buffer: no allocation and no clearing per frame, which at 512^2 cost a
    /// serial 0.5 ms); every value is overwritten, and `normal` is emptied without
    /// options.normals. At a pixel pitch above 1 it assigns render()'s image. On an exception
    /// `frame` holds no valid image.
    void renderInto(const Camera& camera, const ReferenceRenderOptions& options, Image& frame,
                    ReferenceRenderStats* stats = nullptr) const;

    /// One world ray per pixel, from any projection (the slab renderer's oblique parallel
    /// projections onto slab faces). `ray` must be thread-safe; directions must be unit length.
    class RaySource
    {
    public:
        virtual ~RaySource() = default;
        virtual CameraRay ray(int x, int y) const = 0;
        /// Rays (x0 + i, y), i < n, into out[0..n): ray()'s, which a source may make together.
        virtual void rayRow(int x0, int y, int n, CameraRay* out) const
        {
            for (int i = 0; i < n; ++i) out[i] = ray(x0 + i, y);
        }
    };
    /// Renders `width` x `height` rays of `rays` with the same march as render() (same lattice
    /// rule, skipping, shading with the ray direction as headlight, termination). Deterministic.
    Image renderRays(int width, int height, const RaySource& rays, const ReferenceRenderOptions& options = {},
                     ReferenceRenderStats* stats = nullptr) const;

    /// The instruction set of the march that renders with cpuDispatch use here: "avx2" (GCC
    /// and Clang builds for x86-64, on CPUs with AVX2) or "baseline".
    static const char* marchInstructionSet();

    const openvdb::FloatGrid& grid() const { return *mGrid; }
    const TransferFunction& transferFunction() const { return mTf; }
    const ShadingParameters& shading() const { return mShading; }
    /// Smallest voxel spacing (mm): the unit of `stepVoxels`.
    double voxelSizeMm() const { return mVoxelMm; }
    /// Index-space box (continuous coordinates) the rays are clipped to.
    openvdb::BBoxd indexBounds() const { return mIndexBounds; }

    /// The acceleration structure (skip masks, distance map, padded block store with gradients),
    /// built on first use (thread-safe) and cached; `exhaustive` renders never build it.
    class SkipStructure;
    const SkipStructure& skipStructure() const;
    /// Fraction of 2^3 bricks inside the bounds that must be sampled (for reports).
    double occupiedBrickFraction() const;
    /// Memory held by the acceleration structure (builds it).
    std::size_t accelerationBytes() const;

private:
    /// One ray's march, and the renderer of one tile, for instruction set Isa (render/InstructionSet.h).
    template <class Isa> struct RayContext;
    /// renderRays() into `image` (reused where its size is width x height).
    void renderRaysInto(int width, int height, const RaySource& rays, const ReferenceRenderOptions& options,
                        ReferenceRenderStats* stats, Image& image) const;
    /// Working memory of renderTile (render/ReferenceTile.h), one per thread of a render call.
    struct TileScratch;
    template <class Isa>
    void renderTile(const RaySource& rays, const ReferenceRenderOptions& options, const SkipStructure* skip,
                    int tx0, int ty0, int tx1, int ty1, Image& image, ReferenceRenderStats& stats,
                    TileScratch& scratch) const;

    openvdb::FloatGrid::ConstPtr mGrid;
    TransferFunction mTf;
    ShadingParameters mShading;
    openvdb::math::Mat4d mIndexToWorld, mWorldToIndex;
    openvdb::math::Mat3d mGradientToWorld; ///< index-space gradient -> world-space gradient
    double mVoxelMm = 1.0;
    openvdb::BBoxd mIndexBounds;
    mutable std::once_flag mSkipOnce;
    mutable std::unique_ptr<SkipStructure> mSkip;
};

} // namespace vdbslab
