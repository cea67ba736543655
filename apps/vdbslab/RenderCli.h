// vdbslab command: what `render` and `flythrough` share (camera options, timing).
#pragma once

#include "CliCommon.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/Camera.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/SlabRenderer.h>

#include <memory>
#include <string>

namespace vdbslab::cli {

/// Options shared by the rendering subcommands (names follow OpenVDB's vdb_render where they mean
/// the same: -lookat, -up, -fov, -res, -near, -frame, -step, -cpus).
struct RenderArgs
{
    std::string asset;
    std::string res = "512x512";
    double fov = 60.0;
    double nearMm = 0.0;
    bool ortho = false;
    double frameMm = 0.0; ///< ortho frame width (mm); 0 = 80 mm
    double step = 0.5;
    std::string preset = "ctc";
    bool exhaustive = false;
    bool noBeams = false;
    int cpus = 0; ///< 0 = all
    int tile = 32;
    std::string up; ///< "x,y,z"; empty = default
    // Renderer choice (issue 5): the exact reference or the slab renderer and its settings.
    std::string renderer = "reference";
    std::string warp = "mesh";
    std::string cache = "host+texture";
    std::string compositor = "auto";
    double tolerance = 3.0; ///< slab image reuse tolerance, degrees
    double meshMerge = 1.0; ///< mesh warp: planar tolerance of merged grid blocks, voxels
    /// Slab renderer: blend two sets this near their boundary, degrees.
    double switchBlend = SlabRenderOptions{}.switchBlendDegrees;
    int switchFade = 0; ///< slab renderer: cross-fade a set switch over this many frames
    /// Slab renderer: light fragments with their own rays (false: baked, the paper's).
    bool deferredShading = SlabRenderOptions{}.deferredShading;
    float holeFill = SlabRenderOptions{}.holeFillAlpha;   ///< slab renderer: cast pixels below this opacity
    double nearFieldMm = SlabRenderOptions{}.nearFieldMm; ///< slab renderer: exact near field, mm
    int nearFieldPitch = SlabRenderOptions{}.nearFieldPixelPitch;
    int thickness = 0;            ///< slab thickness; 0 = the asset's stored sets (or the default)
    int exactLayers = 0;          ///< slab layers nearest the eye cast exactly
    int pitch = 1;                ///< one ray per pitch x pitch pixels (reference; slab: exact layers)
    float refine = 0.0f;          ///< with pitch > 1: refine threshold (premultiplied RGBA, 0..1)
    std::string diskCache;        ///< slab renderer: L3 disk database folder (empty: none)
    double diskCacheMiB = 4096.0; ///< its budget
    double budgetGiB = 8.0;       ///< --memory-budget: the asset and the frame's images
};

void addRenderOptions(CLI::App* sub, RenderArgs& a);
/// Parses WxH; throws CLI::ValidationError-like InputError on bad text.
void parseResolution(const std::string& text, int& w, int& h);
openvdb::Vec3d parseVec(const std::string& text, const char* what);
/// parseVec for a direction (--up): the zero vector names none and is refused.
openvdb::Vec3d parseDirection(const std::string& text, const char* what);
/// `to - from` for a view direction; refused (naming both flags) when the points coincide.
openvdb::Vec3d directionBetween(const openvdb::Vec3d& from, const openvdb::Vec3d& to, const char* flags);
/// Throws ResourceError (exit 5) before anything is rendered when the asset's grids and one frame
/// of --res on the chosen renderer would need more than --memory-budget. `exr`: an EXR is written
/// (its float channels take 4 bytes a pixel more than a PNG's).
void checkFrameMemory(const RenderArgs& a, const Asset& asset, bool exr);
/// Camera from the common options and a position/direction.
Camera makeCamera(const RenderArgs& a, const openvdb::Vec3d& eye, const openvdb::Vec3d& dir,
                  const openvdb::Vec3d& up);
/// Limits TBB to `cpus` threads for the lifetime of the returned object (0 = no limit).
std::shared_ptr<void> limitThreads(int cpus);
ReferenceRenderOptions renderOptions(const RenderArgs& a, Interrupter* interrupter);
/// The slab renderer's options from the common ones (FrameRenderer.cpp).
SlabRenderOptions slabRenderOptions(const RenderArgs& a, Interrupter* interrupter);

} // namespace vdbslab::cli
