// vdbslab: the timing peers of the benchmarks (issues 4 and 6), run as separate processes on the
// same volume, cameras, image size and sample distance: OpenVDB's `vdb_render` (Debian
// libopenvdb-tools) and VTK's vtkFixedPointVolumeRayCastMapper (Debian python3-vtk9, through
// benchmarks/vtk_peer.py under `xvfb-run`, since Debian's VTK needs an X display). Either peer
// missing is not an error: its PeerTiming says why it did not run.
#pragma once

#include <vdbslab/render/Camera.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/TransferFunction.h>

#include <string>
#include <vector>

namespace vdbslab {

struct Asset;

struct PeerTiming
{
    std::string name;          ///< "vdb_render", "VTK fixed-point CPU mapper"
    bool ran = false;          ///< false: not installed, not applicable or failed (see note)
    std::string note;          ///< why it did not run (or what it ran)
    std::vector<double> ms;    ///< per camera: the peer's own time for one frame
    double medianMs = 0.0;     ///< of ms
    double cpuMsPerFrame = -1; ///< process CPU time per frame, all threads (VTK only; -1: unknown)
};

struct PeerSettings
{
    double stepVoxels = 0.5; ///< sample distance, voxels of the smallest spacing
    int threads = 2;
    std::string workDir;   ///< scratch files (scene JSON, dense raw volume, peer images)
    std::string vtkScript; ///< empty: findVtkPeerScript()
};

/// vdb_render on the asset file `assetPath` (its density grid), one process per camera, timed by
/// its own "ray-tracing completed in" report. Writes workDir/vdb_render.png (the last camera).
PeerTiming timeVdbRender(const std::string& assetPath, const std::vector<Camera>& cameras,
                         const PeerSettings& settings);

/// VTK's CPU ray caster on the asset's density as a dense float volume, with the same transfer
/// function and headlight Phong shading; one process renders every camera after a warm-up frame.
/// Needs an axis-aligned transform with positive spacing. Writes workDir/vtk.png (last camera).
PeerTiming timeVtk(const Asset& asset, const TransferFunction& tf, const ShadingParameters& shading,
                   const std::vector<Camera>& cameras, const PeerSettings& settings);

/// benchmarks/vtk_peer.py: $VDBSLAB_VTK_PEER, else <prefix>/share/vdbslab/vtk_peer.py next to the
/// running executable's <prefix>/bin, else the source tree this library was built from; empty
/// when none exists.
std::string findVtkPeerScript();

} // namespace vdbslab
