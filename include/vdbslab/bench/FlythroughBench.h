// vdbslab: speed against error along a fly-through (issue 6). Every frame of the camera path is
// rendered by the exact reference and by each configuration under test; each configuration gets
// its time per frame and its error against the reference frame, measured side by side in one run.
#pragma once

#include <vdbslab/bench/PeerRenderers.h>
#include <vdbslab/render/ImageMetrics.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/segment/Centerline.h>
#include <vdbslab/util/Interrupt.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace vdbslab {

struct Asset;

/// One renderer setting under test.
struct BenchConfig
{
    std::string name;
    bool reference = false;  ///< the reference caster itself (with `exhaustive`), else the slab renderer
    bool exhaustive = false; ///< reference without empty-space skipping
    SlabRenderOptions slab;  ///< the slab renderer's settings (reference == false)
    double stepVoxels = 0.5; ///< sample distance of this configuration
    int thickness = 0;       ///< slab thickness (voxels); 0: the run's own slab sets
    double thicknessMm = 0;  ///< if > 0, instead: slabThicknessForLength(thicknessMm, spacing)
    /// Reference rows: one ray per pixelPitch x pitch pixels, upsampled bilinearly (the plain
    /// speed-for-error baseline any approximate renderer has to beat). Slab rows use
    /// slab.exactPixelPitch for their exact layers.
    int pixelPitch = 1;
    float refineThreshold = 0.0f; ///< reference rows with pixelPitch > 1: adaptive refinement
    /// Slab rows: after each frame, SlabRenderer::prefetch of the next `prefetchFrames` path
    /// frames, at most `prefetchBudget` images, timed as part of the frame (0: no prefetch).
    int prefetchFrames = 0;
    int prefetchBudget = 4;
    /// Slab rows: an L3 disk database (SlabRenderOptions::diskCachePath) in a temporary folder
    /// that the bench makes and removes; rows with the same label share one (empty: none).
    std::string diskCache;
    /// Slab rows: fly the whole path once untimed first (caches sized to hold it), so the timed
    /// pass measures frames whose slab images and meshes are all cached.
    bool warm = false;
};

/// The default sweep: reference exhaustive / skipping; slab renderer Table 1 (none, host,
/// host+texture caches) and Table 2 (plane, portal, mesh, mipmesh), exact layers 0 / 1 / 2, all
/// with the renderer's defaults (deferred shading, holes cast, sets blended near a boundary, an
/// exact near field), and
/// the slab mesh with the paper's method (lighting baked, holes left, one set at a time).
std::vector<BenchConfig> defaultBenchConfigs();

/// Names of the sweep families benchSweep() knows, in the order "all" runs them.
std::vector<std::string> benchSweepFamilies();
/// The configurations of a comma-separated list of sweep families (issue 6): "default" (above),
/// "thickness" (slab mesh at 6, 12, 24 mm: 8, 16, 32
/// voxels at 0.74 mm), "tolerance" (2, 5, 10 degrees), "step" (the
/// reference and slab mesh at 1.0 / 0.5 / 0.25 voxel; errors stay against the run's 0.5-voxel
/// reference, so the reference rows show its own discretisation error), "grid" (mesh vertex
/// spacing 4, 2, 1 pixels), "switch" (slab-set switches not faded, cross-faded over 4 and 8 frames, and
/// blended by view angle within 5, 10 and 20 degrees of a set boundary), "pitch" (the reference at one ray
/// per 2x2, 4x4 and 8x8 pixels, upsampled, and at 4x4 and 8x8 with adaptive refinement at 8/255; slab mesh
/// with 1 and 2 exact layers cast at pitch 2 and 4), "prefetch" (slab mesh casting the next 8 frames' slab
/// images ahead, at most 2 or 4 per frame), "disk" (slab mesh filling an L3 disk database, and one reading
/// it: the images the row before wrote), "warm" (slab mesh on a second flight of the path with every image
/// and mesh cached, CPU and GL compositor, the CPU one on the regular grid, and both with the paper's
/// method), "shading" (CPU compositor, from the paper's method to the defaults: deferred shading, then sets
/// blended or holes cast, then both, then the exact near field), "near" (the defaults, without a near
/// field, with one of 20, 30, 40 and 70 mm at the default 1 ray per 8x8 px, and the default 50 mm at 2x2
/// and 4x4), or "all". Configurations repeated across families appear once. Throws
/// Error on an unknown family.
std::vector<BenchConfig> benchSweep(const std::string& families);

struct BenchOptions
{
    int frames = 300;
    int width = 512, height = 512;
    double fovDeg = 60.0;
    std::string preset = "ctc"; ///< transfer function: a preset or a .json file (loadTransferFunction)
    std::vector<BenchConfig> configs = defaultBenchConfigs();
    /// Called after every rendered frame with (frames done, frames in all), e.g. a progress bar.
    std::function<void(std::size_t, std::size_t)> progress;
    Interrupter* interrupter = nullptr;
    /// Peers (vdb_render, VTK) on this many frames spread evenly over the path, after the sweep,
    /// between two timings of our reference on the same frames (0: none). vdb_render needs the asset's file:
    /// `assetPath` (empty: vdb_render is skipped).
    int peerFrames = 0;
    std::string assetPath;
    PeerSettings peer; ///< its stepVoxels is set to the reference's 0.5 voxel
    /// Memory for the caches of the slab rows that render side by side. Every slab row keeps its
    /// caches over the whole path, up to their budgets; rows beyond this run in later passes
    /// along the path, each pass rendering the reference again (the same frames) and each row's
    /// speedup taken against its own pass's reference. 0: three fifths of the memory available
    /// at the start (/proc/meminfo), or one pass where that is unknown.
    std::uint64_t memoryBudgetBytes = 0;
    /// The most the frames may hold, with kProcessBytes (the CLI's `--memory-budget`): rows whose
    /// frames (benchRowFrameBytes) would not fit beside the reference's (benchReferenceFrameBytes)
    /// run in later passes, as for the caches; runFlythroughBench throws ResourceError where one
    /// row alone would not fit (checkBenchFrameMemory). 0: no limit.
    std::uint64_t frameBudgetBytes = 0;
};

struct BenchResult
{
    std::string name;
    std::vector<double> ms;         ///< per frame
    std::vector<ImageError> errors; ///< per frame, against the reference frame
    double medianMs = 0, p95Ms = 0, maxMs = 0, fps = 0, speedup = 0; ///< warm frames (after the first)
    double firstMs = 0;                                              ///< the first frame (fills the caches)
    double psnrMedian = 0, psnrWorst = 0, ssimMedian = 0, ssimWorst = 0, maxAbsWorst = 0;
    double off4Median = 0, off4Worst = 0;
    double slabsVisible = 0, slabsRendered = 0, hostHitRate = 0, textureHitRate = 0; ///< means
    double triangles = 0, fragments = 0, compositeMs = 0;                            ///< means
    std::string compositor;
    // Temporal stability (issue 6): the change of each frame from the one before (mean |d| of R,
    // G, B) beyond the reference's own change over the same camera step, in 1/255 units, overall
    // and at the frames where the eye crossed a slab plane or the renderer switched slab sets.
    std::vector<double> change; ///< per frame, mean |frame - previous frame| (frame 0: 0)
    /// Per frame: 1 when the eye crossed a slab plane since the frame before, 2 when the renderer
    /// switched slab sets, else 0; and the slab images it cast (so a jump can be told apart as
    /// an event of the eye or a re-cast of a slab seen from a new direction).
    std::vector<std::uint8_t> events;
    std::vector<std::uint32_t> slabsCast;
    double popMedian = 0, popWorst = 0, popWorstAtCrossing = 0, popWorstAtSwitch = 0;
    /// The 95th and 99th percentiles of the excess over the frames with no event: the method's
    /// own frame-to-frame noise, against which a crossing or a switch either stands out or not.
    double popOrdinaryP95 = 0, popOrdinaryP99 = 0;
    /// An event frame's excess beyond the mean of its two neighbours' (frames f - 1 and f + 1,
    /// both after the first step): the jump the event itself adds to a hard stretch of path.
    /// Median and worst over the crossings and over the switches.
    double popCrossingLocalMedian = 0, popCrossingLocalWorst = 0;
    double popSwitchLocalMedian = 0, popSwitchLocalWorst = 0;
    int planeCrossings = 0, setSwitches = 0;
    // Memory: what the configuration's renderer holds (its slab image, mesh and GL caches and the
    // skip structure of its caster; a reference row: the shared reference's structure), the most
    // over the path; and the most one of its frames raised the process's resident set above where
    // it stood before that frame (the kernel's high-water mark, reset before each frame; 0 where
    // the kernel does not allow the reset).
    std::uint64_t heldBytesPeak = 0, peakTransientBytes = 0;
    /// Reference rows: rays cast per image pixel, mean over the frames (1 at pitch 1; a coarse
    /// grid's 1 / pitch^2 plus what refinement adds). Slab rows: 0 (their casts are not counted).
    double raysPerPixel = 0;
    /// Slab rows: slab images cast ahead by prefetch per frame (mean; also in slabsRendered's
    /// frames' time), and the share of L2 hits that a prefetch had cast.
    double prefetchedPerFrame = 0, prefetchHitShare = 0;
    double diskHitsPerFrame = 0; ///< slab rows: images read from the L3 disk database per frame (mean)
    int pass = 0;                ///< the pass along the path it ran in (BenchOptions' budgets)
};

struct BenchReport
{
    std::string source;
    int frames = 0, width = 0, height = 0;
    std::string preset;           ///< the transfer function (BenchOptions::preset)
    double referenceMedianMs = 0; ///< the reference with skipping, the speedup's unit (first pass)
    std::vector<double> passReferenceMedianMs; ///< the same in each pass along the path
    std::uint64_t memoryBudgetBytes = 0;       ///< the budget the passes were packed to (0: none)
    std::uint64_t frameBudgetBytes = 0;        ///< BenchOptions::frameBudgetBytes (0: none)
    std::vector<double> referenceChange;       ///< per frame, as BenchResult::change
    std::uint64_t peakRssBytes = 0;            ///< the whole run's
    std::vector<BenchResult> results;
    std::vector<PeerTiming> peers;
    std::vector<int> peerFrames; ///< frame indices the peers rendered
    /// Our reference's median over those frames, timed just before and just after the peers so
    /// that the ratios compare runs under the same load.
    double referenceMsAtPeerFrames = 0;
};

/// Runs the sweep along `path` (resampled to options.frames poses). Throws Error on bad input.
BenchReport runFlythroughBench(const Asset& asset, std::shared_ptr<const SlabSets> sets,
                               const std::vector<CameraPathPoint>& path, const BenchOptions& options);
/// The same along the asset's own first (largest) centerline path, stored or computed, with its
/// stored or built slab sets (the CLI's and Python's `bench`).
BenchReport runFlythroughBench(const Asset& asset, const BenchOptions& options);

/// The bench's frames at width x height, in bytes: those of the reference that every pass
/// renders, 128 a pixel (its frame, the one before, a spare, the error measures' scratch), and a
/// row's: its renderer's own buffers and frame (FrameMemory.h: 20 a pixel for the reference, 44
/// for the slab renderer, 20 more with exact layers, 6 with a fade), the frame before, and for a
/// slab row a spare: 40 for a reference row, 84 for a slab row of the default settings.
std::uint64_t benchReferenceFrameBytes(int width, int height);
std::uint64_t benchRowFrameBytes(const BenchConfig& row, int width, int height);
/// What the frames of `rows` hold side by side in one pass, with kProcessBytes (FrameMemory.h).
/// Measured: 621 bytes a pixel for the default sweep (counted 964), 356 for `switch` (644), 236
/// for `tolerance` (380), the slope of the bench's own peak_rss_bytes between 1024^2 and 2048^2
/// (2026-12-24).
std::uint64_t benchFrameBytes(const std::vector<BenchConfig>& rows, int width, int height);
/// The least they need: the reference's frames, the largest row's alone and kProcessBytes; under
/// a frame budget between the two, the rows run in as many passes as it takes.
std::uint64_t benchLeastFrameBytes(const std::vector<BenchConfig>& rows, int width, int height);
/// Throws ResourceError when benchLeastFrameBytes exceeds `budgetBytes`; `hint` ends the message
/// in parentheses (how to raise the budget). The CLI's and Python's `bench` call it before any
/// work, and runFlythroughBench with a frameBudgetBytes.
void checkBenchFrameMemory(const std::vector<BenchConfig>& rows, int width, int height,
                           std::uint64_t budgetBytes, const std::string& hint);

/// Fills r's popping figures (popMedian ... popSwitchLocalWorst, planeCrossings, setSwitches)
/// from its per-frame `change` and `events` and the reference's per-frame change (frame 0 is the
/// start and counts in none). runFlythroughBench calls it per configuration.
void summarizeTemporalStability(BenchResult& r, const std::vector<double>& referenceChange);
std::string benchCsv(const BenchReport& report);      ///< one row per configuration
std::string benchJson(const BenchReport& report);     ///< summary and per-frame figures
std::string benchMarkdown(const BenchReport& report); ///< the paper's Tables 1 and 2 plus error columns
/// Speed-vs-error scatter plot (PNG) with the Pareto front marked; throws OutputError.
void writeSpeedErrorPlot(const BenchReport& report, const std::string& path);

} // namespace vdbslab
